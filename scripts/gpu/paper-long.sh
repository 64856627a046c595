#!/usr/bin/env bash
# GPU job `paper-long`: experiments/paper-long.toml (the "number of agents" experiment at 10M
# env steps per seed, 36 runs), continued from STATE_DIR for JOB_BUDGET_S seconds (docs/gpu-jobs.md).
#   bash scripts/gpu/paper-long.sh STATE_DIR OUT_DIR
JOB_FILE=experiments/paper-long.toml JOB_NAME=paper-long exec bash "$(dirname "$0")/paper.sh" "$@"
