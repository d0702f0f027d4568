#!/usr/bin/env bash
# Installs what GUARD's commands and tests need beyond the Rust toolchain:
# a local Python environment (.venv) with shapely, used to check plans,
# and pymavlink, for the PX4 test vehicle.
# Safe to run again; does nothing that is already done.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "setup: cargo is missing: install Rust (rustup) first" >&2; exit 1; }
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
if ! .venv/bin/python -c "import shapely" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "shapely>=2,<3"
fi
# pymavlink: an independent MAVLink implementation, for the PX4 test vehicle.
if ! .venv/bin/python -c "import pymavlink" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check "pymavlink>=2.4,<3"
fi
