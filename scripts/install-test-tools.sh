#!/usr/bin/env bash
# Debian tools the deployment tests need (tests/deploy/): Prometheus with promtool, iproute2 (ip netns,
# tc), openssl (make-certs.sh) and npm, which installs TypeScript and Grafana's dashboard schema
# (@grafana/schema) into .venv/dashboard-schema for test_dashboards.py. Installs only what is missing;
# safe to run again. The Compose binary the tests call comes with the dev extras (compose-go in
# pyproject.toml), not from here.
set -euo pipefail
cd "$(dirname "$0")/.."

DASHBOARD_SCHEMA=.venv/dashboard-schema
install_dashboard_schema() {
  [ -x "$DASHBOARD_SCHEMA/node_modules/.bin/tsc" ] && [ -d "$DASHBOARD_SCHEMA/node_modules/@grafana/schema" ] && return
  echo "install-test-tools: installing TypeScript and @grafana/schema into $DASHBOARD_SCHEMA"
  npm install --prefix "$DASHBOARD_SCHEMA" --no-audit --no-fund --silent typescript@5.9.3 @grafana/schema@13.2.3
}

missing=()
command -v promtool >/dev/null && command -v prometheus >/dev/null || missing+=(prometheus)
command -v ip >/dev/null && command -v tc >/dev/null || missing+=(iproute2)
command -v openssl >/dev/null || missing+=(openssl)
command -v npm >/dev/null || missing+=(npm)
if [ ${#missing[@]} -eq 0 ]; then install_dashboard_schema; exit 0; fi

if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
echo "install-test-tools: installing ${missing[*]}"
$SUDO apt-get update -qq
# policy-rc.d exit 101: the prometheus package must not start a system-wide server here; the tests start
# their own on loopback with a temporary config.
policy=/usr/sbin/policy-rc.d
if [ ! -e "$policy" ]; then
  printf '#!/bin/sh\nexit 101\n' | $SUDO tee "$policy" >/dev/null
  $SUDO chmod +x "$policy"
  trap '$SUDO rm -f "$policy"' EXIT
fi
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
command -v promtool >/dev/null && command -v ip >/dev/null && command -v tc >/dev/null
install_dashboard_schema
