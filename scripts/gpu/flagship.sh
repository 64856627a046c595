#!/usr/bin/env bash
# GPU job `flagship`: experiments/flagship.toml, continued from STATE_DIR for JOB_BUDGET_S seconds
# (docs/gpu-jobs.md). Its v1 cells need warp-lang importable (MJX's Warp backend): on the lent
# machine, unpack ../shared/device/fetch-warp.sh's parts into /tmp/site first.
#   bash scripts/gpu/flagship.sh STATE_DIR OUT_DIR
JOB_FILE=experiments/flagship.toml JOB_NAME=flagship exec bash "$(dirname "$0")/paper.sh" "$@"
