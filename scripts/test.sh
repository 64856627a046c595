#!/usr/bin/env bash
# The README's test command: on a fresh machine, installs everything the test suite needs
# and runs all of it. .ci/run calls exactly this script.
#
#   1. Debian's chromium + chromium-driver for the leaderboard page test (only when missing;
#      as root or through sudo). Without them the browser test fails: it is never skipped.
#   2. A fresh virtualenv .venv-test (never the Quickstart's .venv) with the exact, hashed
#      lock requirements/dev.lock (what our numbers were measured with), then this checkout
#      in editable mode without dependencies (everything came from the lock).
#   3. pytest over the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    echo "scripts/test.sh: installing Debian's chromium and chromium-driver for the browser test" >&2
    if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO="sudo"; else
        echo "scripts/test.sh: error: chromium/chromedriver missing and no root or sudo to install them;" \
             "install Debian's 'chromium' and 'chromium-driver' packages, then rerun" >&2
        exit 1
    fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
        chromium chromium-driver >/dev/null
fi

VENV=.venv-test
rm -rf "$VENV"
python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --require-hashes -r requirements/dev.lock
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
exec "$VENV/bin/python" -m pytest -q "$@"
