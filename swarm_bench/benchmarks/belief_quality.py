"""How good and how costly the beliefs are: calibration, error and step cost, comm on and off.

    python -m swarm_bench.benchmarks.belief_quality --task catmouse-continuous --policy greedy \\
        --episodes 64 --out belief_quality.json

For each communication setting (the task's ``comm_radius``, and ``-1`` = off) it runs
``episodes`` whole episodes of a scripted policy on ``swarm_bench.make(task, belief=True)``
in one jitted, vmapped scan and reports, averaged over every agent-step of live episodes
(each agent over the entities it tracks: the other agents and the mice still active):

- ``calibration``: the share of true positions inside the belief's 95% region (a
  calibrated Gaussian belief gives 0.95; higher is under-confident, lower over-confident);
- ``error``: distance of the belief mean (continuous) or mode (grid) from the truth;
- ``nll``: negative log-likelihood of the truth under the belief.

It also times one batched step (``Batched(AutoReset(env), B)``, random actions, outputs
consumed, compilation excluded) with and without the belief wrapper on the current
device, so the belief's share of a training step is measured, not guessed. Calibration is
device-independent; timings are only meaningful on the device that made them.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

#: What is averaged: ``info["belief_<name>"]`` of the belief wrapper.
QUALITY = ("calibration", "error", "nll")


def belief_quality(task: str, comm_radius: float | None, policy: str = "greedy", episodes: int = 64,
                   seed: int = 0, belief_options: dict[str, Any] | None = None,
                   **overrides: Any) -> dict[str, float]:
    """Mean ``calibration``, ``error`` and ``nll`` over live agent-steps of ``episodes`` episodes.

    ``comm_radius=None`` keeps the task's own radius; ``belief_options`` are
    ``make_belief_env`` keyword arguments (e.g. ``{"calibrated": True}``). Shapes: one
    ``[episodes]`` batch.
    """
    import jax
    import jax.numpy as jnp

    import swarm_bench
    from swarm_bench.policies import make_policy

    if comm_radius is not None:
        overrides = dict(overrides, comm_radius=comm_radius)
    from swarm_bench.belief.wrapper import make_belief_env

    env = make_belief_env(swarm_bench.make(task, **overrides), **(belief_options or {}))
    act = make_policy(policy, env)
    horizon = int(env.cfg.max_steps)

    def episode(key):
        k_reset, k_act = jax.random.split(key)
        state, ts = env.reset(k_reset)

        def body(carry, t):
            state, obs, done, acc = carry
            a = act(None, obs, env.global_state(state), jax.random.fold_in(k_act, t), state=state)
            state, ts = env.step(state, a)
            live = (~done).astype(jnp.float32)
            acc = {k: acc[k] + live * jnp.mean(ts.info[f"belief_{k}"]) for k in QUALITY} | {
                "steps": acc["steps"] + live}
            return (state, ts.obs, done | ts.done, acc), None

        acc0 = {k: jnp.float32(0.0) for k in (*QUALITY, "steps")}
        (_, _, _, acc), _ = jax.lax.scan(body, (state, ts.obs, jnp.bool_(False), acc0),
                                         jnp.arange(horizon, dtype=jnp.int32))
        return acc

    keys = jax.random.split(jax.random.key(seed), episodes)
    acc = jax.device_get(jax.jit(jax.vmap(episode))(keys))
    steps = float(acc["steps"].sum())
    return {k: float(acc[k].sum() / steps) for k in QUALITY} | {"agent_steps": steps}


def step_cost(task: str, batch: int, steps: int = 50, belief: bool = True, **overrides: Any) -> float:
    """Env-steps/s of ``Batched(AutoReset(make(task, belief)), batch)`` under random actions."""
    import jax
    import jax.numpy as jnp

    import swarm_bench
    from swarm_bench.core.wrappers import AutoReset, Batched
    from swarm_bench.policies import random_policy

    env = swarm_bench.make(task, belief=belief, **overrides)
    benv = Batched(AutoReset(env), batch)
    act = jax.vmap(random_policy(env), in_axes=(None, 0, 0, 0))

    def run(key):
        state, ts = benv.reset(key)

        def body(carry, k):
            state, total = carry
            a = act(None, ts.obs, jnp.zeros((batch, 1)), jax.random.split(k, batch))
            state, out = benv.step(state, a)
            total = total + jnp.sum(out.obs) + jnp.sum(out.reward)
            return (state, total), None

        (_, total), _ = jax.lax.scan(body, (state, jnp.float32(0.0)), jax.random.split(key, steps))
        return total

    f = jax.jit(run)
    f(jax.random.key(0)).block_until_ready()
    best = float("inf")
    for r in range(2):
        t = time.perf_counter()
        f(jax.random.key(r + 1)).block_until_ready()
        best = min(best, time.perf_counter() - t)
    return batch * steps / best


def main(argv: list[str] | None = None) -> None:
    """Print (and optionally write) calibration with comm on/off and the belief's step cost."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="catmouse-continuous")
    p.add_argument("--policy", default="greedy", choices=("greedy", "random"))
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--batch", type=int, default=0, help="batch of the step-cost timing (0: skip it)")
    p.add_argument("--calibrated", action="store_true",
                   help="also measure the calibrated Gaussian belief (continuous tasks)")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    import jax

    import swarm_bench

    own = float(swarm_bench.make(a.task).cfg.comm_radius)
    rows: dict[str, Any] = {"task": a.task, "policy": a.policy, "episodes": a.episodes,
                            "device": jax.devices()[0].device_kind, "jax": jax.__version__, "quality": {}}
    for label, radius in ((f"comm {own:g}", None), ("comm off", -1.0)):
        rows["quality"][label] = belief_quality(a.task, radius, a.policy, a.episodes)
        if a.calibrated:
            rows["quality"][f"{label}, calibrated"] = belief_quality(
                a.task, radius, a.policy, a.episodes, belief_options={"calibrated": True})
    if a.batch:
        rows["steps_per_s"] = {"belief": step_cost(a.task, a.batch, belief=True),
                               "plain": step_cost(a.task, a.batch, belief=False), "batch": a.batch}
    if a.out:
        from swarm_bench.core.io import atomic_write_json

        atomic_write_json(a.out, rows)
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
