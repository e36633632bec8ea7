#!/usr/bin/env bash
# Create .venv and install the pinned environment; safe to run again (skips when nothing changed).
# Needs Python 3.11 and Debian's libusb-1.0-0 for Open3D and Mesa's EGL with llvmpipe for the simulator's
# raster renderer (installed here when missing).
set -euo pipefail
cd "$(dirname "$0")/.."

missing=()
libs="$(ldconfig -p 2>/dev/null || true)"
grep -q 'libusb-1.0.so.0' <<<"$libs" || missing+=(libusb-1.0-0)
grep -q 'libEGL_mesa.so.0' <<<"$libs" || missing+=(libegl-mesa0)
grep -q 'libEGL.so.1' <<<"$libs" || missing+=(libegl1)
grep -q 'libGL.so.1' <<<"$libs" || missing+=(libgl1)
ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1 || missing+=(libgl1-mesa-dri)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]} (Open3D needs libusb, the raster renderer Mesa's EGL and llvmpipe)"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null || PYTHON=python3
if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
  echo "setup: SAGE needs Python 3.11 (torch 2.14.1 wheels); found $("$PYTHON" --version)" >&2
  exit 1
fi

# The package is installed in strict editable mode: a tree of links under build/ in which sage/common and
# sage/services are common/ and services/ (setup.py), as in a wheel, so that type checkers see what Python
# imports. The links are made for the files present at install time: when a package file is added, moved
# or removed (the second stamp, a hash of their names), the tree is made again, which takes seconds.
package_files() { find src/sage common services -name __pycache__ -prune -o -type f -print | LC_ALL=C sort; }
stamp=".venv/.installed-$(cat pyproject.toml setup.py constraints.txt | sha256sum | cut -c1-16)"
linked=".venv/.linked-$(package_files | sha256sum | cut -c1-16)"
strict=(--no-build-isolation --config-settings editable_mode=strict)
if [ ! -f "$stamp" ]; then
  [ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
  echo "setup: installing pinned dependencies into .venv (torch is large: several minutes the first time)"
  .venv/bin/python -m pip install -q --upgrade "pip>=24"
  .venv/bin/python -m pip install -q "setuptools>=77"  # the build backend, for --no-build-isolation
  .venv/bin/python -m pip install -q -c constraints.txt "${strict[@]}" -e '.[dev]'
  rm -f .venv/.installed-* .venv/.linked-*
  touch "$stamp" "$linked"
elif [ ! -f "$linked" ] || ! .venv/bin/python -P -c 'import sage.common, sage.services' 2>/dev/null; then
  echo "setup: package files changed: linking them into build/ again"
  .venv/bin/python -m pip install -q --no-deps "${strict[@]}" -e .
  rm -f .venv/.linked-*
  touch "$linked"
fi
