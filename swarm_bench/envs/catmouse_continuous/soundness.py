"""Physical soundness of catmouse-continuous-v1 rollouts: penetration, escapes, energy.

    python -m swarm_bench.envs.catmouse_continuous.soundness --batch 16 --steps 200 n_cats=16 n_mice=8

Runs ``batch`` episodes of ``steps`` control steps (no auto-reset: episodes that end keep
stepping their last state, which is still physics) under four action sequences:

- ``random``: uniform actions each step; ``bang``: +-1 per axis, flipping at random
  (the largest force changes); ``greedy``: v0's chase of the nearest seen mouse;
- ``pile``: every cat drives at full force toward the arena centre (a crush of bodies);
- ``corner``: every cat drives bang-bang (+-1 per axis) toward the lower-left corner, each
  axis flipping away from it with probability 0.2 per step (repeated impacts on two walls
  and on the bodies already wedged there).

Penetrations are measured at every control step from positions (``env.penetration``) and
summarised over body-steps as a histogram carried through the scan (never as stacked scan
outputs, which came back as zeros under MJX-Warp). Reported in metres: max and 99.9th
percentile of body-body, wall and obstacle penetration, the body-steps deeper than the bar
(``BAR_FRACTION`` of the smaller radius: ``*_over_bar``), count of centres inside an obstacle
or outside the arena, and the largest kinetic energy of an env (J).
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

#: Histogram of penetration depths: BINS bins of BIN metres (deeper values go to the last).
BINS, BIN = 400, 0.00025
#: The soundness bar: penetration deeper than this fraction of the smaller body radius counts.
BAR_FRACTION = 0.2
POLICIES = ("random", "bang", "greedy", "pile", "corner")


def _actions(env, policy: str, state, key: jax.Array, prev: jax.Array) -> jax.Array:
    """Force actions ``[n_cats, 2]`` of one of :data:`POLICIES` (``prev``: last actions)."""
    if policy == "random":
        return jax.random.uniform(key, env.action_shape, minval=-1.0, maxval=1.0)
    if policy == "bang":
        flip = jax.random.bernoulli(key, 0.3, env.action_shape)
        return jnp.where(flip, -prev, prev)
    if policy == "greedy":
        return env.greedy_actions(state, key)
    if policy == "corner":
        away = jax.random.bernoulli(key, 0.2, env.action_shape)
        return jnp.where(away, 1.0, -1.0)
    pos = state.qpos.reshape(-1, 2)[: env.num_agents]
    to_c = env.cfg.arena_size / 2 - pos
    return to_c / jnp.maximum(jnp.linalg.norm(to_c, axis=-1, keepdims=True), 1e-6)


def measure(env, policy: str, batch: int, steps: int, seed: int = 0) -> dict:
    """Soundness summary (see the module docstring) of ``batch`` x ``steps`` under ``policy``."""
    bar = BAR_FRACTION * min(env.cfg.cat_radius, env.cfg.mouse_radius)

    def one(key):
        k0, k1, k2 = jax.random.split(key, 3)
        state, _ = env.reset(k0)
        a0 = jnp.sign(jax.random.uniform(k1, env.action_shape, minval=-1.0, maxval=1.0))

        def body(carry, k):
            state, prev, hist, mx, n_in, ke, over = carry
            a = _actions(env, policy, state, k, prev)
            state, _ = env.step(state, a)
            pen = env.penetration(state)
            for i, name in enumerate(("body", "wall", "obstacle")):
                b = jnp.minimum((pen[name] / BIN).astype(jnp.int32), BINS - 1)
                hist = hist.at[i].add(jnp.zeros(BINS, jnp.int32).at[b].add(1))
                mx = mx.at[i].max(jnp.max(pen[name]))
                over = over.at[i].add(jnp.sum(pen[name] > bar))
            n = env.num_agents
            v = state.qvel.reshape(-1, 2)
            mass = jnp.r_[jnp.full(n, 1.0), jnp.full(env.n_mice, env.cfg.mouse_mass)]
            ke = jnp.maximum(ke, 0.5 * jnp.sum(mass * jnp.sum(v * v, -1)))
            return (state, a, hist, mx, n_in + jnp.sum(pen["inside"]), ke, over), None

        init = (state, a0, jnp.zeros((3, BINS), jnp.int32), jnp.zeros(3), jnp.int32(0), jnp.float32(0),
                jnp.zeros(3, jnp.int32))
        (_, _, hist, mx, n_in, ke, over), _ = jax.lax.scan(body, init, jax.random.split(k2, steps))
        return hist, mx, n_in, ke, over

    keys = jax.random.split(jax.random.key(seed), batch)
    hist, mx, n_in, ke, over = jax.jit(jax.vmap(one))(keys)
    over = np.asarray(over).sum(0)
    hist = np.asarray(hist).sum(0)
    out = {"policy": policy, "batch": batch, "steps": steps, "body_steps": int(hist[0].sum())}
    for i, name in enumerate(("body", "wall", "obstacle")):
        cdf = np.cumsum(hist[i]) / hist[i].sum()
        out[f"{name}_p999"] = float((np.searchsorted(cdf, 0.999) + 1) * BIN)   # bin upper edge
        out[f"{name}_max"] = float(np.asarray(mx)[:, i].max())
        out[f"{name}_over_bar"] = int(over[i])
    out["inside_or_outside"] = int(np.asarray(n_in).sum())
    out["max_kinetic_energy"] = float(np.asarray(ke).max())
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI: print one JSON line per policy for the task variant given by the overrides."""
    import swarm_bench
    from swarm_bench.core.config import parse_cli_overrides

    p = argparse.ArgumentParser(prog="python -m swarm_bench.envs.catmouse_continuous.soundness")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--policies", default=",".join(POLICIES), help=f"comma-separated subset of {POLICIES}")
    p.add_argument("--task", default="catmouse-continuous-v1")
    p.add_argument("overrides", nargs="*", metavar="key=value")
    args = p.parse_args(argv)
    policies = args.policies.split(",")
    if set(policies) - set(POLICIES):
        p.error(f"unknown policies {sorted(set(policies) - set(POLICIES))}; choose from {POLICIES}")
    env = swarm_bench.make(args.task, **parse_cli_overrides(args.overrides))
    for pol in policies:
        row = measure(env, pol, args.batch, args.steps)
        row.update(task=args.task, impl=env.impl, overrides=" ".join(args.overrides))
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
