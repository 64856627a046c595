#!/usr/bin/env bash
# The README's test command: on a fresh machine, installs everything the test suite needs
# and runs all of it. .ci/run calls exactly this script.
#
#   1. Debian's chromium + chromium-driver (leaderboard page test) and libosmesa6 (software
#      OpenGL for rendering), only when missing, as root or through sudo.
#   2. A fresh virtualenv .venv-test (never the Quickstart's .venv) with the exact, hashed
#      lock requirements/dev.lock (what our numbers were measured with), then this checkout
#      in editable mode without dependencies (everything came from the lock).
#      No bytecode is compiled at install (--no-compile): Python compiles the modules the
#      tests import when they are first imported, instead of every file of every package.
#   3. pytest over the whole suite, on 2 workers (pytest-xdist), printing its slowest items
#      (--durations in pyproject.toml's addopts, the one place it is set: a slow new test is
#      visible the day it lands) and rewriting tests/durations.json (the next run's file order).
set -euo pipefail
cd "$(dirname "$0")/.."

# Debian packages the suite needs: chromium + chromium-driver (the leaderboard page test)
# and Mesa's OpenGL (libosmesa6, libegl1, libgl1-mesa-dri: MuJoCo rendering, EGL then OSMesa). Installed only
# when missing; without them those tests fail, they are never skipped.
missing=()
for pkg in chromium chromium-driver libosmesa6 libegl1 libgl1-mesa-dri; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "scripts/test.sh: installing Debian packages: ${missing[*]}" >&2
    if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO="sudo"; else
        echo "scripts/test.sh: error: ${missing[*]} missing and no root or sudo to install them;" \
             "install them with apt-get, then rerun" >&2
        exit 1
    fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

VENV=.venv-test
rm -rf "$VENV"
python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile \
    --require-hashes -r requirements/dev.lock
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-compile --require-hashes --no-deps \
    -r requirements/nodeps.lock
"$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
# The environment is complete: .ci/run starts the leaderboard checks beside the suite now.
touch "$VENV/INSTALLED"
# Two workers, one test file each at a time: most of the suite's time is single-threaded
# JAX compilation, so the 2-core CI machine runs it in about half the wall time. Each file
# stays on one worker (its module fixtures compile once); tests/conftest.py starts the
# slowest files of the last whole run first (tests/durations.json) and shares compiled
# programs between the workers (docs/architecture.md).
exec "$VENV/bin/python" -m pytest -q -n 2 --dist loadfile "$@"
