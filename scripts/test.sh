#!/usr/bin/env bash
# Set up a fresh machine and run every check: the README's second command and .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
# The lstm extra pins torch==2.13.0, whose CPU build lies on this kind of machine's disk, so
# CI runs the LSTM tests without downloading a multi-GB CUDA build. The cluster extra (Dask)
# is for the tests that run the sweeps on a LocalCluster.
.venv/bin/pip install -q -e '.[dev,lstm,cluster]'
# The browser tests of `rig label serve` drive Debian's Chromium through Playwright (in the
# dev extra); Playwright's own browser download needs a network this machine does not have.
if ! command -v chromium >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" -eq 0 ]; then
        echo "installing chromium (Debian package) for the browser tests..."
        { DEBIAN_FRONTEND=noninteractive apt-get update -qq \
            && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } \
            || echo "SKIP: chromium could not be installed; the browser tests skip and say why"
    else
        echo "SKIP: chromium is not installed and apt-get as root is not here; the browser tests skip"
    fi
fi
.venv/bin/ruff check .
.venv/bin/lint-imports
# the type checker over every package ([tool.mypy] in pyproject.toml says what it checks)
.venv/bin/mypy
if [ -x scripts/check_firmware.sh ]; then
    scripts/check_firmware.sh
fi
# -rs: every skipped test is listed with its reason
.venv/bin/python -m pytest -rs "$@"
