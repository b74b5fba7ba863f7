#!/usr/bin/env bash
# Set up a fresh machine and run every check: the README's second command and .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/pip install -q -e '.[dev]'
.venv/bin/ruff check .
.venv/bin/lint-imports
if [ -x scripts/check_firmware.sh ]; then
    scripts/check_firmware.sh
fi
.venv/bin/python -m pytest "$@"
