#!/usr/bin/env bash
# GPU job `paper`: the paper's suite (experiments/paper.toml: 120 runs for 144 cells, 10 seeds, both rule
# sets, five algorithms), continued from STATE_DIR for JOB_BUDGET_S seconds (docs/gpu-jobs.md).
#   bash scripts/gpu/paper.sh STATE_DIR OUT_DIR
# Toy run on a CPU: JOB_ARGS="--seeds 2 --steps 4096 --jobs 1" bash scripts/gpu/paper.sh "" /tmp/out
source "$(dirname "$0")/_common.sh"
# shellcheck disable=SC2086
exec "$PY" -m swarm_bench.jobs experiment "${JOB_FILE:-experiments/paper.toml}" --name "${JOB_NAME:-paper}" \
    --state "$JOB_STATE" --out "$JOB_OUT" --budget-s "$JOB_BUDGET_S" ${JOB_ARGS:-}
