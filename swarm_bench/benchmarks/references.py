"""Does the scripted greedy reference beat random on every setting used for normalisation?

    python -m swarm_bench.benchmarks.references --episodes 100            # the full table
    python -m swarm_bench.benchmarks.references --episodes 20 --grid-only  # grid settings only

Normalised scores put random and greedy at 0 and 1 (the worse and the better of the two,
``swarm_bench.experiments.report``), so the greedy reference is only a yardstick where it
beats random. The settings checked are every registered task's default config and every
distinct task setting of ``experiments/paper.toml`` (both rule sets). ``obs_radius`` and
``comm_radius`` are dropped from the paper's settings before deduplication: they change
only what agents see and say, not the dynamics, and neither reference reads them (random
reads nothing; the grid references read the full state).

Both policies run on the evaluation keys of ``swarm-bench eval`` (``eval_keys(seed,
episodes)``) in one compiled, vmapped program per setting (a per-episode flag picks the
policy), so a setting costs one compilation. The table gives the mean team return (summed
over agents) and the catch rate of each, and whether greedy is ahead.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

#: Task keys that change neither the dynamics nor either reference policy (module docstring).
_OBSERVATION_ONLY = ("obs_radius", "comm_radius")
#: The paper's experiment file (relative to the repository root).
PAPER_PLAN = Path(__file__).resolve().parents[2] / "experiments" / "paper.toml"


def settings(plan: str | Path | None = PAPER_PLAN, defaults: bool = True,
             grid_only: bool = False) -> list[tuple[str, dict[str, Any]]]:
    """``(task_id, overrides)`` to check: task defaults, then the plan's distinct settings."""
    from swarm_bench.registry import config_hash, resolve, resolved_config, task_ids

    out: list[tuple[str, dict[str, Any]]] = []
    seen: set[str] = set()

    def add(task: str, overrides: dict[str, Any]) -> None:
        spec = resolve(task)
        if grid_only and spec.env_class().metric != "chebyshev":
            return
        task = spec.task_id
        ident = config_hash(task, resolved_config(spec, overrides))  # a default given twice counts once
        if ident not in seen:
            seen.add(ident)
            out.append((task, overrides))

    if defaults:
        for tid in task_ids():
            add(tid, {})
    if plan is not None:
        from swarm_bench.experiments.spec import load_plan

        for cell in load_plan(plan, seeds=1).cells:
            ov = {k: v for k, v in cell.task_overrides if k not in _OBSERVATION_ONLY}
            add(cell.task, ov)
    return out


def compare(task: str, overrides: dict[str, Any], episodes: int, eval_seed: int = 0) -> dict[str, Any]:
    """Random and greedy on ``episodes`` evaluation keys: mean team return and catch rate of each.

    Returns ``{"task", "overrides", "episodes", "random": {...}, "greedy": {...},
    "greedy_beats_random": bool}`` with per-policy ``team_return`` (mean, summed over agents),
    ``team_return_sem`` and ``catch_rate`` (mean).
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    import swarm_bench
    from swarm_bench.evaluation import eval_keys
    from swarm_bench.policies import greedy_policy, random_policy

    env = swarm_bench.make(task, **overrides)
    rand, greedy = random_policy(env), greedy_policy(env)
    horizon = int(env.cfg.max_steps)

    def episode(key, use_greedy):
        # The same key layout as evaluation.make_evaluator (reset key, then per-step act keys).
        k_reset, k_act = jax.random.split(key)
        state, ts = env.reset(k_reset)

        def body(carry, t):
            state, obs, done, ret = carry
            k = jax.random.fold_in(k_act, t)
            gs = env.global_state(state)
            a = jnp.where(use_greedy, greedy(None, obs, gs, k, state=state).astype(jnp.float32),
                          rand(None, obs, gs, k).astype(jnp.float32))
            a = a.astype(jnp.int32 if hasattr(env.action_space, "n") else jnp.float32)  # x64 is off
            new, ts = env.step(state, a)
            ret = ret + jnp.where(done, 0.0, jnp.sum(ts.reward))
            keep = lambda old, x: jax.tree.map(lambda o, y: jnp.where(done, o, y), old, x)  # noqa: E731
            return (keep(state, new), keep(obs, ts.obs), done | ts.done, ret), None

        (state, _, _, ret), _ = jax.lax.scan(body, (state, ts.obs, jnp.bool_(False), jnp.float32(0.0)),
                                             jnp.arange(horizon, dtype=jnp.int32))
        active = env.locality_view(state).target_active
        return ret, jnp.mean((~active).astype(jnp.float32))

    keys = eval_keys(eval_seed, episodes)
    flags = jnp.arange(2 * episodes) >= episodes
    ret, rate = jax.device_get(jax.jit(jax.vmap(episode))(jnp.concatenate([keys, keys]), flags))
    row: dict[str, Any] = {"task": task, "overrides": overrides, "episodes": episodes}
    for name, sl in (("random", slice(0, episodes)), ("greedy", slice(episodes, None))):
        r = np.asarray(ret[sl], np.float64)
        row[name] = {"team_return": float(r.mean()), "team_return_sem": float(r.std() / np.sqrt(episodes)),
                     "catch_rate": float(np.mean(rate[sl]))}
    row["greedy_beats_random"] = row["greedy"]["team_return"] > row["random"]["team_return"]
    return row


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`compare` rows (one line per setting)."""
    def cell(p: dict[str, float]) -> str:
        return f"{p['team_return']:.1f} ± {p['team_return_sem']:.1f} ({p['catch_rate']:.2f})"

    lines = ["| task | setting | random: team return (catch rate) | greedy: team return (catch rate) "
             "| greedy ahead |", "|---|---|---|---|---|"]
    for r in rows:
        ov = " ".join(f"{k}={v}" for k, v in sorted(r["overrides"].items())) or "default"
        lines.append(f"| {r['task']} | {ov} | {cell(r['random'])} | {cell(r['greedy'])} | "
                     f"{'yes' if r['greedy_beats_random'] else '**no**'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the table; exit 1 when greedy does not beat random somewhere."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes per policy (default 100)")
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--grid-only", action="store_true", help="only the grid tasks (fast on a CPU)")
    p.add_argument("--out", default=None, help="also write the rows as JSON here")
    a = p.parse_args(argv)
    rows = []
    for task, ov in settings(grid_only=a.grid_only):
        t0 = time.perf_counter()
        rows.append(compare(task, ov, a.episodes, a.eval_seed))
        print(markdown(rows[-1:]).splitlines()[-1], f"<!-- {time.perf_counter() - t0:.0f} s -->", flush=True)
    print()
    print(markdown(rows))
    if a.out:
        from swarm_bench.core.io import atomic_write_json

        atomic_write_json(a.out, rows, indent=1)
    return 0 if all(r["greedy_beats_random"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
