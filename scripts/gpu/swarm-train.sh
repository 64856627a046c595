#!/usr/bin/env bash
# GPU job `swarm-train`: experiments/swarm-train.toml, continued from STATE_DIR for JOB_BUDGET_S seconds
# (docs/gpu-jobs.md). 
#   bash scripts/gpu/swarm-train.sh STATE_DIR OUT_DIR
JOB_FILE=experiments/swarm-train.toml JOB_NAME=swarm-train exec bash "$(dirname "$0")/paper.sh" "$@"
