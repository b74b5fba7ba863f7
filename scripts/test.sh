#!/usr/bin/env bash
# Set up a fresh machine and run every check: the README's second command and .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
# The lstm extra pins torch==2.13.0, whose CPU build lies on this kind of machine's disk, so
# CI runs the LSTM tests without downloading a multi-GB CUDA build. The cluster extra (Dask)
# is for the tests that run the sweeps on a LocalCluster.
.venv/bin/pip install -q -e '.[dev,lstm,cluster]'
.venv/bin/ruff check .
.venv/bin/lint-imports
if [ -x scripts/check_firmware.sh ]; then
    scripts/check_firmware.sh
fi
.venv/bin/python -m pytest "$@"
