"""Environment throughput per batch size (the library behind ``swarm-bench bench TASK``).

For every batch size B the task is wrapped as ``Batched(AutoReset(make(task)), B)`` and
one jitted function runs ``jax.lax.scan`` over ``--steps`` steps with uniformly random
valid actions drawn inside the scan. Observations, rewards, done flags and every
``info`` entry are summed into the scan carry, so XLA cannot drop any of the work a
learner would consume. Compile time (lower + compile, once) is reported apart from the
best-of-``--repeats`` wall time of the compiled function (``block_until_ready``)::

    swarm-bench bench lumberjacks-grid n_agents=3 --batch 1,64,1024 --steps 100 --json out.json

Python use: :func:`bench_task` returns one dict per batch size.
"""

from __future__ import annotations

import os
import time
from typing import Any

from swarm_bench.core.device_memory import is_out_of_memory, largest_fitting_batch

DEFAULT_BATCHES = "1,64,1024,16384"


def parse_batches(text: str) -> list[int]:
    """``"1,64,1024"`` -> ``[1, 64, 1024]``; raises ``ValueError`` on anything else."""
    out = []
    for item in str(text).split(","):
        item = item.strip()
        try:
            b = int(item)
        except ValueError:
            raise ValueError(
                f"--batch {text!r}: {item!r} is not an integer; give comma-separated batch sizes, "
                "e.g. --batch 1,64,1024"
            ) from None
        if b < 1:
            raise ValueError(f"--batch {text!r}: batch sizes must be >= 1, got {b}")
        out.append(b)
    return out


def host_cpu() -> str:
    """CPU model name of this host (``/proc/cpuinfo`` where available) and core count."""
    import platform

    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{name}, {os.cpu_count()} cores"


def _random_actions(env, key, num_envs: int):
    """Uniform random valid joint actions ``[num_envs, n_agents, *action_shape]``."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    shape = (num_envs, *env.action_shape)
    if env.discrete_actions:
        # floor(u * n) rather than randint: randint draws twice the bits (for exact
        # uniformity), which on CPUs cost as much as a whole grid step. The bias,
        # below n * 2^-23, does not matter for a throughput benchmark.
        n = int(env.action_space.n)
        u = jax.random.uniform(key, shape)
        return jnp.minimum(jnp.floor(u * n).astype(jnp.int32), n - 1)
    low = np.broadcast_to(np.asarray(env.action_space.low, np.float32), env.action_space.shape)
    high = np.broadcast_to(np.asarray(env.action_space.high, np.float32), env.action_space.shape)
    # Unbounded dimensions (none in our tasks) are sampled in [-1, 1].
    low = np.where(np.isfinite(low), low, -1.0)
    high = np.where(np.isfinite(high), high, 1.0)
    return jax.random.uniform(key, shape, jnp.float32, jnp.asarray(low), jnp.asarray(high))


def _consume(ts) -> Any:
    """Scalar float32 that depends on every output of a batched ``Timestep``."""
    import jax
    import jax.numpy as jnp

    leaves = [ts.obs, ts.reward, ts.terminated, ts.truncated, *jax.tree.leaves(ts.info)]
    return sum(jnp.sum(x.astype(jnp.float32)) for x in leaves)


def bench_task(task_id: str, batches: list[int], steps: int = 100, repeats: int = 3,
               overrides: dict[str, Any] | None = None, seed: int = 0,
               full_reset: bool = False) -> list[dict[str, Any]]:
    """Measure env-steps/s of ``task_id`` for each batch size.

    Args:
        task_id: registered task (``"lumberjacks-grid-v0"`` or a family name).
        batches: batch sizes (number of parallel envs), each >= 1.
        steps: steps per timed scan (>= 1).
        repeats: timed runs per batch size; the best (shortest) counts (>= 1).
        overrides: task parameters, validated like ``make`` does.
        seed: PRNG seed of the resets and random actions.
        full_reset: evaluate a reset for every env at every step (the plain
            ``vmap(AutoReset.step)``) instead of the compacted auto-reset of ``Batched``.

    Returns:
        One dict per batch size with ``task``, ``config_hash``, ``batch``, ``steps``,
        ``repeats``, ``num_agents``, ``compile_s`` (lower + XLA compile, seconds),
        ``best_s`` (best wall time of one scan, seconds), ``env_steps_per_s``
        (``batch * steps / best_s``), ``agent_steps_per_s`` (times ``num_agents``),
        ``device`` and ``jax_version``.

    Raises:
        ValueError: unknown task, bad overrides, or non-positive sizes.
    """
    import jax

    import swarm_bench

    overrides = dict(overrides or {})
    if int(steps) < 1 or int(repeats) < 1:
        raise ValueError(f"steps and repeats must be >= 1, got steps={steps}, repeats={repeats}")
    batches = [int(b) for b in batches]
    if not batches or min(batches) < 1:
        raise ValueError(f"batch sizes must be >= 1, got {batches}")
    base = swarm_bench.make(task_id, **overrides)  # validates task id and overrides first
    device = jax.devices()[0].device_kind
    results = []

    def run(b: int, n: int = int(steps), r: int = int(repeats)):
        return _measure(task_id, overrides, b, n, r, seed, full_reset)

    for batch in batches:
        try:
            compile_s, best, acc = run(batch)
        except Exception as exc:
            if not is_out_of_memory(exc):
                raise
            fit = max((r["batch"] for r in results), default=None)
            if fit is None:  # nothing measured yet: halve until a batch fits (1 step, 1 repeat)
                fit = largest_fitting_batch(lambda b: run(b, 1, 1), batch)
            hint = f"the largest batch that fit was {fit}: use --batch {fit}" if fit else \
                "not even a batch of 1 fit: free the device or use another one"
            raise ValueError(f"--batch {batch}: out of device memory (RESOURCE_EXHAUSTED); {hint}") from None
        env_sps = batch * int(steps) / best
        results.append({
            "task": base.task_id,
            "config_hash": base.config_hash,
            "overrides": {k: str(v) for k, v in overrides.items()},
            "batch": batch,
            "steps": int(steps),
            "repeats": int(repeats),
            "num_agents": int(base.num_agents),
            "compile_s": round(compile_s, 4),
            "best_s": best,
            "env_steps_per_s": env_sps,
            "agent_steps_per_s": env_sps * base.num_agents,
            "checksum_finite": bool(jax.numpy.isfinite(acc)),
            "reset": "full" if full_reset else "compacted",
            "device": device,
            "jax_version": jax.__version__,
        })
    return results


def _measure(task_id: str, overrides: dict[str, Any], batch: int, steps: int, repeats: int, seed: int,
             full_reset: bool) -> tuple[float, float, Any]:
    """``(compile_s, best_s, checksum)`` of one batch size (see :func:`bench_task`)."""
    import jax

    import swarm_bench
    from swarm_bench.core.wrappers import AutoReset, Batched

    # full_reset: the plain vmap(AutoReset.step), which evaluates a reset for every env
    # at every step (the A/B baseline of the compacted reset).
    env = Batched(AutoReset(swarm_bench.make(task_id, **overrides)), batch, compact=not full_reset)

    def rollout(state, key):
        def body(carry, _):
            state, key, acc = carry
            key, k_act = jax.random.split(key)
            state, ts = env.step(state, _random_actions(env, k_act, batch))
            return (state, key, acc + _consume(ts)), None

        init = (state, key, jax.numpy.float32(0.0))
        (state, key, acc), _ = jax.lax.scan(body, init, None, length=steps)
        return state, key, acc

    key = jax.random.key(seed)
    key, k_reset = jax.random.split(key)
    state, _ = jax.jit(env.reset)(k_reset)
    jax.block_until_ready(state)
    t0 = time.perf_counter()
    compiled = jax.jit(rollout).lower(state, key).compile()
    compile_s = time.perf_counter() - t0
    # One untimed warm-up run (allocations, thread pools), then the timed repeats.
    state, key, acc = jax.block_until_ready(compiled(state, key))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        state, key, acc = jax.block_until_ready(compiled(state, key))
        best = min(best, time.perf_counter() - t0)
    return compile_s, best, acc


def format_table(results: list[dict[str, Any]]) -> str:
    """Human-readable table of :func:`bench_task` results (one row per batch size)."""
    head = f"{'batch':>8}  {'compile s':>10}  {'env-steps/s':>14}  {'agent-steps/s':>14}"
    rows = [head]
    for r in results:
        rows.append(f"{r['batch']:>8}  {r['compile_s']:>10.2f}  {r['env_steps_per_s']:>14,.0f}  "
                    f"{r['agent_steps_per_s']:>14,.0f}")
    return "\n".join(rows)
