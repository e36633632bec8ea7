#!/usr/bin/env bash
# The test command: set up, then lint, type-check and run every test tier (see docs/development.md).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/install-test-tools.sh
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1 MPLBACKEND=Agg YOLO_CONFIG_DIR="${YOLO_CONFIG_DIR:-$PWD/.venv/ultralytics}"
echo "== ruff"; .venv/bin/ruff check . && .venv/bin/ruff format --check .
echo "== mypy"; .venv/bin/mypy
# The import contracts of pyproject.toml (the package is src/sage, so the checkout root holds no `sage` that
# could shadow the installed one, which has sage.common and sage.services).
echo "== lint-imports"; .venv/bin/lint-imports --no-cache --no-logo
echo "== pytest"; .venv/bin/pytest "$@"
echo "== eval smoke (harness end to end; throughput in episodes per hour)"
smoke_dir="$(mktemp -d)"
.venv/bin/sage eval --config smoke --no-progress --json --out "$smoke_dir/smoke" > "$smoke_dir/smoke.json"
.venv/bin/python -c 'import json, sys; s = json.load(open(sys.argv[1]))["session"]; print("smoke: {episodes_run} episodes, {queries_written} queries in {wall_s:.0f} s; {five_query_episodes_per_hour:.1f} five-query episodes per hour".format(**s))' "$smoke_dir/smoke.json"
rm -rf "$smoke_dir"
