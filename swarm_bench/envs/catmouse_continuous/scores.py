"""Random and greedy-chase reference scores of catmouse-continuous (for the task card).

    python -m swarm_bench.envs.catmouse_continuous.scores --episodes 1000 --cats 1 2 3 4

Every episode runs to its end (termination or ``max_steps``) inside one jitted
``lax.scan``; episodes are ``jax.vmap``-ed. Reported per setting: mean episode return per
cat (undiscounted, summed over steps, averaged over cats) with its standard error, mean
number of mice caught, fraction of episodes with every mouse caught, and mean length.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous


def random_actions(env: CatMouseContinuous, state, key: jax.Array) -> jax.Array:
    """Uniform samples from each cat's action Box, ``[n_cats, action_dim]``."""
    lo, hi = float(env.action_space.low[0]), float(env.action_space.high[0])
    return jax.random.uniform(key, env.action_shape, minval=lo, maxval=hi)


def evaluate(env: CatMouseContinuous, episodes: int, seed: int = 0) -> dict[str, dict[str, float]]:
    """Run ``episodes`` episodes of each of "random" and "greedy"; summary stats per policy.

    Both policies run in one compiled, vmapped program (a per-episode flag picks the
    policy), so each cat count compiles once.
    """
    steps = env.cfg.max_steps

    def episode(key, greedy):
        k_reset, k_run = jax.random.split(key)
        state, _ = env.reset(k_reset)

        def body(carry, k):
            state, ret, length, done, caught = carry
            a = jnp.where(greedy, env.greedy_actions(state, k), random_actions(env, state, k))
            state, ts = env.step(state, a)
            live = ~done
            ret = ret + jnp.where(live, jnp.mean(ts.reward), 0.0)
            length = length + live.astype(jnp.int32)
            caught = jnp.where(live, ts.info["n_caught"], caught)
            return (state, ret, length, done | ts.done, caught), None

        init = (state, jnp.float32(0), jnp.int32(0), jnp.bool_(False), jnp.int32(0))
        (_, ret, length, _, caught), _ = jax.lax.scan(body, init, jax.random.split(k_run, steps))
        return ret, length, caught

    keys = jax.random.split(jax.random.key(seed), 2 * episodes)
    flags = jnp.arange(2 * episodes) >= episodes
    ret, length, caught = jax.jit(jax.vmap(episode))(keys, flags)
    out = {}
    for name, sl in (("random", slice(0, episodes)), ("greedy", slice(episodes, None))):
        r, ln, c = ret[sl], length[sl], caught[sl]
        out[name] = {
            "return": float(jnp.mean(r)),
            "return_sem": float(jnp.std(r) / jnp.sqrt(episodes)),
            "caught": float(jnp.mean(c)),
            "all_caught": float(jnp.mean(c == env.n_mice)),
            "length": float(jnp.mean(ln)),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """CLI: print a markdown table of random/greedy scores for several cat counts."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--cats", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="", help="JSON file for the results")
    p.add_argument("overrides", nargs="*", help="task overrides key=value")
    a = p.parse_args(argv)
    from swarm_bench.core.config import apply_overrides, parse_cli_overrides

    rows = []
    print("| cats | policy | return per cat | mice caught | all caught | length |")
    print("|---|---|---|---|---|---|")
    for n in a.cats:
        cfg = apply_overrides(CatMouseContinuous.default_config(),
                              {**parse_cli_overrides(a.overrides), "n_cats": n}, "catmouse-continuous")
        env = CatMouseContinuous(cfg)
        t0 = time.time()
        res = evaluate(env, a.episodes, a.seed)
        for pol, r in res.items():
            rows.append({"cats": n, "policy": pol, "episodes": a.episodes, "overrides": a.overrides, **r})
            print(f"| {n} | {pol} | {r['return']:.2f} ± {r['return_sem']:.2f} | {r['caught']:.2f} / "
                  f"{env.n_mice} | {100 * r['all_caught']:.1f}% | {r['length']:.1f} |"
                  f"  <!-- {time.time() - t0:.0f}s -->", flush=True)
    if a.out:
        from swarm_bench.core.io import atomic_write_json

        atomic_write_json(a.out, rows, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
