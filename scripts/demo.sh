#!/usr/bin/env bash
# The main job: set up, then the multi-object search demo on the built-in simulator.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1 MPLBACKEND=Agg YOLO_CONFIG_DIR="${YOLO_CONFIG_DIR:-$PWD/.venv/ultralytics}"
exec .venv/bin/sage demo "$@"
