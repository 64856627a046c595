"""Steps/s of the ecosystem adapters next to the functional API (docs/perf-adapters-cpu.md).

    JAX_PLATFORMS=cpu python -m swarm_bench.benchmarks.adapters --tasks catmouse-grid-v0 --seconds 2

For each task it times, after one warm-up call (compilation excluded):

- ``functional-1``: ``jax.jit(env.step)`` on one env, blocking on every step (the
  latency floor the single-env adapters pay);
- ``pettingzoo``: :class:`swarm_bench.pettingzoo.SwarmParallelEnv` stepping one env
  with dict actions (NumPy in and out, resets at episode ends);
- ``functional-N``: the jitted ``Batched(AutoReset(env), N)`` step, blocking per step;
- ``vector-N``: :class:`swarm_bench.gymnasium.SwarmVectorEnv` with ``N`` envs (NumPy
  actions in, NumPy obs/rewards/infos out).

Env-steps/s count every sub-environment (``N`` per batched step). Actions are drawn
before timing so only the env and the adapter are measured. Run it as a module
(``python -m``), like every harness in :mod:`swarm_bench.benchmarks`.
"""

from __future__ import annotations

import argparse
import platform
import time


def _timed(fn, seconds: float) -> tuple[int, float]:
    """Call ``fn(i)`` until ``seconds`` pass; returns (calls, elapsed seconds)."""
    fn(0)  # warm-up (compilation)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fn(n)
        n += 1
    return n, time.perf_counter() - t0


def bench_task(task_id: str, num_envs: int, seconds: float) -> list[dict]:
    """Rows ``{task, api, batch, steps_per_s}`` for the four measurements of ``task_id``."""
    import jax
    import numpy as np

    import swarm_bench
    from swarm_bench.core.wrappers import AutoReset, Batched
    from swarm_bench.gymnasium import SwarmVectorEnv
    from swarm_bench.pettingzoo import parallel_env

    env = swarm_bench.make(task_id)
    rng = np.random.default_rng(0)
    pool = 64

    def draw(lead):
        shape = (*lead, *env.action_shape)
        if env.discrete_actions:
            return rng.integers(0, env.action_space.n, size=shape).astype(np.int32)
        return rng.uniform(env.action_space.low, env.action_space.high, size=shape).astype(np.float32)

    rows = []

    def add(api, batch, calls, secs):
        rows.append({"task": task_id, "api": api, "batch": batch, "steps_per_s": calls * batch / secs})

    # Functional, one env.
    step1 = jax.jit(env.step)
    s1 = {"state": jax.jit(env.reset)(jax.random.key(0))[0]}
    acts1 = [jax.device_put(a) for a in draw((pool,))]

    def f1(i):
        s1["state"], ts = step1(s1["state"], acts1[i % pool])
        ts.reward.block_until_ready()

    add("functional-1", 1, *_timed(f1, seconds))

    # PettingZoo, one env.
    pz = parallel_env(task_id)
    pz.reset(seed=0)
    names = pz.possible_agents
    dicts = [{a: row[j] for j, a in enumerate(names)} for row in draw((pool,))]

    def fpz(i):
        if not pz.agents:
            pz.reset()
        pz.step(dicts[i % pool])

    add("pettingzoo", 1, *_timed(fpz, seconds))

    # Functional, batched with auto-reset.
    benv = Batched(AutoReset(env), num_envs)
    stepn = jax.jit(benv.step)
    sn = {"state": jax.jit(benv.reset)(jax.random.key(0))[0]}
    actsn = [jax.device_put(draw((num_envs,))) for _ in range(4)]

    def fn(i):
        sn["state"], ts = stepn(sn["state"], actsn[i % 4])
        ts.reward.block_until_ready()

    add(f"functional-{num_envs}", num_envs, *_timed(fn, seconds))

    # Gymnasium VectorEnv.
    venv = SwarmVectorEnv(task_id, num_envs=num_envs)
    venv.reset(seed=0)
    actsv = [draw((num_envs,)).reshape(num_envs, -1) for _ in range(4)]
    add(f"vector-{num_envs}", num_envs, *_timed(lambda i: venv.step(actsv[i % 4]), seconds))
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print a Markdown table of env-steps/s per task and API."""
    import jax

    import swarm_bench

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", nargs="*", default=None, help="task ids (default: all registered)")
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--seconds", type=float, default=2.0, help="timing window per measurement")
    args = p.parse_args(argv)
    tasks = args.tasks or swarm_bench.task_ids()
    dev = jax.devices()[0]
    print(f"device: {dev.platform} ({dev.device_kind}), {platform.processor() or platform.machine()}, "
          f"jax {jax.__version__}")
    print("| task | API | batch | env-steps/s |\n| --- | --- | ---: | ---: |")
    for tid in tasks:
        for r in bench_task(tid, args.num_envs, args.seconds):
            print(f"| {r['task']} | {r['api']} | {r['batch']} | {r['steps_per_s']:,.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
