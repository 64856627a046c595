#!/usr/bin/env bash
# GPU job `bench` (issue 32, docs/gpu-jobs.md): one run of at most 9 minutes that measures
#   1. the trainer harness: IPPO, 10 seeds vmapped, on both grid tasks and catmouse-continuous-v0,
#      the current defaults beside the speed levers (fewer, larger minibatches; fewer epochs);
#   2. bench_v1: v1's memory estimate against XLA, v1 (Warp) against MPE and VMAS at 16 + 8,
#      32 + 16 and 64 + 32 (largest batch the memory estimate fits), v1's stage profile;
#   3. the swarm: catmouse-swarm 64..4096 cats at B = 64 against MPE, and its stage profile.
# Every harness prints JSON lines as it goes and writes its file after every row or part, so a
# run cut short keeps what it measured. Files in OUT_DIR: trainer.json, v1.json, swarm-steps.json,
# swarm-profile.json, log.txt (at most 8 MB). STATE_DIR is not read (one run is the whole job).
#   bash scripts/gpu/bench.sh "" OUT_DIR
# Toy run on a CPU (MJX-JAX measured as "warp", tiny batches; minutes on 2 cores):
#   BENCH_TOY=1 JOB_BUDGET_S=300 bash scripts/gpu/bench.sh "" /tmp/bench
source "$(dirname "$0")/_common.sh"
LOG="$JOB_OUT/log.txt"
: > "$LOG"
START=$(date +%s)
# VMAS (PyTorch) for bench_v1 --vmas: torch comes with the GPU image; vmas and its pure-Python
# dependencies come from .whl/ when this Python does not have them.
if ! "$PY" -c "import vmas" >/dev/null 2>&1 && ls .whl/vmas-*.whl >/dev/null 2>&1; then
    "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site-vmas \
        .whl/vmas-*.whl .whl/gym-0*.whl .whl/gym_notices-*.whl .whl/pyglet-*.whl .whl/six-*.whl \
        .whl/cloudpickle-*.whl >> "$LOG" 2>&1 || echo "bench: vmas wheels did not install" | tee -a "$LOG"
    export PYTHONPATH=${PYTHONPATH:+$PYTHONPATH:}/tmp/site-vmas
fi

# Seconds left of the budget, less what later steps are promised (so one slow step cannot take
# the others' time).
left() { echo $(( JOB_BUDGET_S - ($(date +%s) - START) - $1 )); }
step() {   # step NAME RESERVE_S COMMAND...: run with a timeout of the time left minus RESERVE_S
    local name=$1 reserve=$2
    shift 2
    local t
    t=$(left "$reserve")
    if [ "$t" -lt 20 ]; then
        echo "bench: $name skipped (budget)" | tee -a "$LOG"
        return 0
    fi
    echo "bench: $name (up to ${t}s): $*" | tee -a "$LOG"
    timeout --signal=INT --kill-after=15 "$t" "$@" 2>&1 | tee -a "$LOG" \
        | grep -v "limit reached\|please increase\|To disable the print warning" || true
    echo "bench: $name done ($(( $(date +%s) - START ))s)" | tee -a "$LOG"
}

if [ "${BENCH_TOY:-0}" = 1 ]; then
    V1_ARGS=(--impl jax --batch-div 2048 --sizes 3+2 --steps 2 --reps 1 --memory-batch 8192)
    TR_ARGS=(--seeds 2 --chunk 1 --variants "catmouse-grid/ippo:num_envs=64;num_steps=8")
    SW_STEPS=(--sizes 16,64 --batch 2 --steps 2 --repeats 1)
    SW_PROF=(--sizes 64 --batch 2 --steps 2 --repeats 1)
else
    V1_ARGS=(--sizes 16+8,32+16,64+32 --batch-pick fit --steps 50 --reps 2)
    # Defaults first (the rows issue 32's table compares), then the levers; deferred critic on.
    D="x.deferred=true"
    TR_ARGS=(--seeds 10 --chunk 10 --phases 2 --variants "catmouse-grid/ippo:$D;num_envs=4096;num_steps=8,\
catmouse-grid/ippo:$D;num_envs=4096;num_steps=8;num_minibatches=2,\
catmouse-grid/ippo:$D;num_envs=4096;num_steps=8;num_minibatches=2;update_epochs=2,\
lumberjacks-grid/ippo:$D;num_envs=4096;num_steps=8,\
lumberjacks-grid/ippo:$D;num_envs=4096;num_steps=8;num_minibatches=2,\
catmouse-continuous-v0/ippo:$D,\
catmouse-continuous-v0/ippo:$D;num_minibatches=2")
    SW_STEPS=(--sizes 64,256,1024,4096 --batch 64 --steps 20 --repeats 2 --mpe --mpe-max-cats 1024)
    SW_PROF=(--sizes 1024 --batch 64 --steps 10 --repeats 2)
fi

step trainer 330 "$PY" -m swarm_bench.benchmarks.trainer "${TR_ARGS[@]}" --out "$JOB_OUT/trainer.json"
step bench_v1 150 "$PY" -m swarm_bench.benchmarks.bench_v1 --parts memory,speed,stages "${V1_ARGS[@]}" \
    --vmas --budget-s "$(left 170)" --out "$JOB_OUT/v1.json"
step swarm-steps 45 "$PY" -m swarm_bench.benchmarks.swarm steps "${SW_STEPS[@]}" --budget-s "$(left 100)" \
    --out "$JOB_OUT/swarm-steps.json"
step swarm-profile 0 "$PY" -m swarm_bench.benchmarks.swarm profile "${SW_PROF[@]}" \
    --out "$JOB_OUT/swarm-profile.json"
# The log's last 8 MB (the job format's file limit is 16 MB).
tail -c 8000000 "$LOG" > "$LOG.tmp" && mv "$LOG.tmp" "$LOG"
echo "bench: finished in $(( $(date +%s) - START ))s; files: $(ls "$JOB_OUT" | tr '\n' ' ')"
