"""Swarm-scale harnesses (issue 27): the neighbour search against dense, and catmouse-swarm's
step cost per agent as the swarm grows.

``neighbours``: one jitted :func:`swarm_bench.core.neighbours.knn_grid` and one
:func:`~swarm_bench.core.neighbours.knn_dense` of ``N`` agents against themselves (``k``
nearest within radius 1, self excluded) at a fixed density (``N / L^2``), on ``batch``
worlds at once (vmapped), best of ``repeats``; the crossover is the smallest ``N`` where the
grid wins. ``steps``: ``Batched(AutoReset(catmouse-swarm))`` at 64, 256, 1024, 4096 cats per
world (mice: half as many; the arena grows to keep the density), uniform random actions in
a ``lax.scan``, reported as agent-steps/s (cats only) with the exponent ``b`` of the
least-squares fit ``time per env-step ~ N^b`` (``b = 1``: flat cost per agent; ``null`` for a
single size). ``profile``: each stage of the step alone (cell grid build, neighbour gather,
observation, catches, communication and components, mice, physics) beside the full step::

    python -m swarm_bench.benchmarks.swarm neighbours --sizes 16,64,256,1024,4096
    python -m swarm_bench.benchmarks.swarm steps --sizes 64,256,1024,4096 --batch 1 --out swarm.json
    python -m swarm_bench.benchmarks.swarm profile --sizes 1024 --batch 64 --out profile.json

``--budget-s`` starts no new size after that many seconds; every row is printed and written to
``--out`` as soon as it is measured.

Both print one JSON line per size and a table; ``--out`` writes them atomically. Record the
device with the numbers: timings from different devices are not comparable.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarm_bench.core import neighbours as nbmod
from swarm_bench.core.io import atomic_write_json


def _best_time(fn, args, repeats: int) -> tuple[float, float]:
    """(compile + first run s, best of ``repeats`` runs s) of a jitted ``fn(*args)``."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best


def fit_exponent(sizes: list[int], seconds: list[float]) -> float | None:
    """Slope ``b`` of the least-squares line ``log(seconds) = a + b log(size)``; None for fewer
    than two distinct sizes (no slope; JSON has no NaN, and a NaN here once lost a run's rows)."""
    if len(set(sizes)) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(seconds), 1)[0])


def bench_neighbours(sizes: list[int], *, density: float = 0.25, k: int = 8, cell_capacity: int = 8,
                     batch: int = 8, repeats: int = 5, seed: int = 0) -> list[dict[str, Any]]:
    """Grid vs dense neighbour search per size (module docstring); one dict per size."""
    rows = []
    for n in sizes:
        side = math.sqrt(n / density)
        pos = jax.random.uniform(jax.random.key(seed), (batch, n, 2), maxval=side)
        grid = jax.jit(jax.vmap(lambda p, s=side: nbmod.knn_grid(
            p, p, 1.0, k, world_size=s, cell_capacity=cell_capacity, exclude_self=True)))
        dense = jax.jit(jax.vmap(lambda p: nbmod.knn_dense(p, p, 1.0, k, exclude_self=True)))
        gc, gt = _best_time(grid, (pos,), repeats)
        dc, dt = _best_time(dense, (pos,), repeats)
        g, d = grid(pos), dense(pos)
        rows.append({"n": n, "arena_m": side, "batch": batch, "k": k, "cell_capacity": cell_capacity,
                     "grid_s": gt, "dense_s": dt, "grid_first_s": gc, "dense_first_s": dc,
                     "grid_over_dense": gt / dt, "overflow": int(jnp.max(g.overflow)),
                     "equal": bool(jnp.all(g.index == d.index)) if int(jnp.max(g.overflow)) == 0 else None})
    return rows


def bench_steps(sizes: list[int], *, batch: int = 1, steps: int = 20, repeats: int = 3, seed: int = 0,
                task: str = "catmouse-swarm", budget_s: float = math.inf,
                on_row=None) -> list[dict[str, Any]]:
    """agent-steps/s of ``task`` at ``n_cats`` in ``sizes`` (``n_mice = n_cats // 2``); sizes
    that would start after ``budget_s`` seconds are left out; ``on_row(row)`` is called as each
    row is done (so a cut-off run keeps what it measured)."""
    t_start = time.perf_counter()
    import swarm_bench
    from swarm_bench.core.wrappers import AutoReset, Batched

    rows = []
    for n in sizes:
        if time.perf_counter() - t_start > budget_s:
            break
        env = Batched(AutoReset(swarm_bench.make(task, n_cats=n, n_mice=max(n // 2, 1))), batch)
        shape = (batch, *env.action_shape)

        def run(state, key, env=env, shape=shape):
            def body(carry, k):
                s, acc = carry
                a = jax.random.uniform(k, shape, minval=-1.0, maxval=1.0)
                s, ts = env.step(s, a)
                acc = acc + jnp.sum(ts.obs) + jnp.sum(ts.reward) + jnp.sum(ts.info["components"])
                return (s, acc), None
            (state, acc), _ = jax.lax.scan(body, (state, jnp.float32(0)), jax.random.split(key, steps))
            return state, acc

        fn = jax.jit(run)
        state, _ = jax.jit(env.reset)(jax.random.key(seed))
        first, best = _best_time(fn, (state, jax.random.key(seed + 1)), repeats)
        rows.append({"n_cats": n, "n_mice": max(n // 2, 1), "arena_m": env.env.env.cfg.arena_size,
                     "batch": batch, "steps": steps, "compile_and_first_s": first, "best_s": best,
                     "env_steps_per_s": batch * steps / best,
                     "agent_steps_per_s": batch * steps * n / best,
                     "us_per_agent_step": best / (batch * steps * n) * 1e6})
        if on_row is not None:
            on_row(rows[-1])
    return rows


def _swarm_stages(env) -> dict[str, Any]:
    """``name -> fn(state, actions, key)`` of one catmouse-swarm world: each stage of the step
    alone, as the step runs it (same searches, radii and sizes)."""
    from swarm_bench.core.components import components_from_neighbours

    n, c = env.num_agents, env.cfg

    def split(s):
        p = s.qpos.reshape(-1, 2)
        return p[:n], p[n:]

    def grid_build(s, a, k):                      # one query: the cost is building the cell table
        cat, _ = split(s)
        return env._near(cat[:1], cat, c.obs_radius, c.k_neighbours).index

    def gather(s, a, k):                          # N queries of k = K: build + gather + select
        cat, _ = split(s)
        return env._near(cat, cat, c.obs_radius, c.k_neighbours, exclude_self=True).index

    def catches(s, a, k):
        cat, mouse = split(s)
        per_cat = env._near(cat, mouse, c.catch_radius, 1, target_active=~s.caught)
        per_mouse = env._near(mouse, cat, c.catch_radius, 1)
        return per_cat.count + jnp.sum(per_mouse.count)

    def comm(s, a, k):
        cat, _ = split(s)
        return env._near(cat, cat, c.comm_radius, c.comm_k, exclude_self=True).index

    def components(s, a, k):
        return components_from_neighbours(comm(s, a, k))

    def mice_stage(s, a, k):
        cat, mouse = split(s)
        return env._mice(k, cat, mouse, s)[0]

    def physics(s, a, k):
        return env._physics(s.qpos, s.qvel, env._force(a))[0]

    def full(s, a, k):
        s2, ts = env.step(s.replace(key=k), a)
        return (jnp.sum(ts.obs) + jnp.sum(ts.reward) + jnp.sum(ts.info["components"])
                + jnp.sum(s2.qpos))

    return {"cell grid build (cats, 1 query)": grid_build,
            "neighbour gather + select (cats -> cats, k = K)": gather,
            "observation (2 searches + features)": lambda s, a, k: env._get_obs(s),
            "catches (2 searches, catch radius)": catches,
            "communication search (k = comm_k)": comm,
            "communication search + components": components,
            "mice (search + evasion)": mice_stage,
            "physics (Euler substeps + walls)": physics,
            "full step (env.step)": full}


def bench_profile(n_cats: int, *, batch: int = 8, steps: int = 10, repeats: int = 3, seed: int = 0,
                  task: str = "catmouse-swarm") -> list[dict[str, Any]]:
    """Stage profile of catmouse-swarm's step at ``n_cats`` (``n_mice = n_cats // 2``): every
    stage of :func:`_swarm_stages` alone, vmapped over ``batch`` worlds, in a jitted scan over
    the ``steps`` states of one random-action rollout (distinct inputs every step, outputs
    summed so nothing is dropped); seconds per env-step (best of ``repeats``), and its share
    of the full step's time. Stages overlap (the observation holds two searches; components
    include the communication search), so shares do not add up to 1."""
    import swarm_bench

    env = swarm_bench.make(task, n_cats=n_cats, n_mice=max(n_cats // 2, 1))
    keys = jax.random.split(jax.random.key(seed), batch)
    state, _ = jax.jit(jax.vmap(env.reset))(keys)
    acts = jax.random.uniform(jax.random.key(seed + 1), (steps, batch, *env.action_shape), minval=-1.0,
                              maxval=1.0)

    def advance(s, a):
        s2, _ = jax.vmap(env.step)(s, a)
        return s2, s
    _, states = jax.jit(lambda s0: jax.lax.scan(advance, s0, acts))(state)   # [steps, batch, ...]
    step_keys = jax.random.split(jax.random.key(seed + 2), steps * batch).reshape(steps, batch)
    rows = []
    for name, fn in _swarm_stages(env).items():
        def run(states, acts, ks, fn=fn):
            def body(acc, x):
                s, a, k = x
                out = jax.vmap(fn)(s, a, k)
                return acc + jnp.sum(jnp.asarray(out, jnp.float32)), None
            return jax.lax.scan(body, jnp.float32(0), (states, acts, ks))[0]
        first, best = _best_time(jax.jit(run), (states, acts, step_keys), repeats)
        rows.append({"stage": name, "n_cats": n_cats, "n_mice": max(n_cats // 2, 1), "batch": batch,
                     "steps": steps, "compile_and_first_s": first, "s_per_env_step": best / (steps * batch),
                     "us_per_agent_step": best / (steps * batch * n_cats) * 1e6})
    full = rows[-1]["s_per_env_step"]
    for r in rows:
        r["share_of_full_step"] = r["s_per_env_step"] / full
    return rows


def add_mpe(rows: list[dict[str, Any]], *, max_cats: int = 1024, repeats: int = 3,
            budget_s: float = math.inf) -> None:
    """Add JaxMARL MPE ``simple_tag`` (same cats and mice, no obstacles, continuous actions,
    every output consumed) at each row's batch and steps, in this process, as
    ``mpe_agent_steps_per_s`` (cats only, as ours) and ``ours_over_mpe``; rows above
    ``max_cats`` (MPE's step is O(N^2) per world and its per-agent dicts trace slowly) or that
    fail (e.g. out of memory) get ``mpe_error`` instead."""
    from swarm_bench.benchmarks.bench_vs_mpe import bench_mpe

    t_start = time.perf_counter()
    for r in rows:
        if r["n_cats"] > max_cats:
            r["mpe_error"] = f"not run above {max_cats} cats"
            continue
        if time.perf_counter() - t_start > budget_s:
            r["mpe_error"] = "not run: out of --budget-s"
            continue
        try:
            rate = bench_mpe(r["n_cats"], r["n_mice"], r["batch"], r["steps"], repeats)
        except Exception as e:  # noqa: BLE001  (one size out of memory must not lose the others)
            r["mpe_error"] = f"{type(e).__name__}: {e}"[:300]
            continue
        r["mpe_agent_steps_per_s"] = rate * r["n_cats"]
        r["ours_over_mpe"] = r["agent_steps_per_s"] / r["mpe_agent_steps_per_s"]


def main(argv: list[str] | None = None) -> None:
    """Command line of this module (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("what", choices=("neighbours", "steps", "profile"))
    p.add_argument("--sizes", default=None, help="comma-separated agent counts")
    p.add_argument("--batch", type=int, default=None, help="worlds per call (neighbours 8, steps 1)")
    p.add_argument("--steps", type=int, default=20, help="steps per timed scan (steps only)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="also write the rows to this JSON file")
    p.add_argument("--mpe", action="store_true", help="steps: also JaxMARL MPE simple_tag at each size")
    p.add_argument("--mpe-max-cats", type=int, default=1024, help="steps: largest size MPE is run at")
    p.add_argument("--budget-s", type=float, default=math.inf,
                   help="steps/profile: start no new size after this many seconds (rows so far are kept)")
    a = p.parse_args(argv)
    t_start = time.perf_counter()
    summary: dict[str, Any] = {"what": a.what, "device": str(jax.devices()[0].device_kind),
                               "backend": jax.default_backend(), "jax": jax.__version__, "rows": []}

    def keep(row):   # print and write each row as it is done: a cut-off run keeps its numbers
        summary["rows"].append(row)
        print(json.dumps(row), flush=True)
        if a.out:
            atomic_write_json(a.out, summary)

    if a.what == "neighbours":
        sizes = [int(s) for s in (a.sizes or "16,32,64,128,256,512,1024,2048,4096").split(",")]
        for r in bench_neighbours(sizes, batch=a.batch or 8, repeats=a.repeats):
            keep(r)
    elif a.what == "profile":
        for n in [int(s) for s in (a.sizes or "256").split(",")]:
            if time.perf_counter() - t_start > a.budget_s:
                break
            for r in bench_profile(n, batch=a.batch or 8, steps=a.steps, repeats=a.repeats):
                keep(r)
    else:
        sizes = [int(s) for s in (a.sizes or "64,256,1024,4096").split(",")]
        bench_steps(sizes, batch=a.batch or 1, steps=a.steps, repeats=a.repeats, budget_s=a.budget_s,
                    on_row=keep)
        if a.mpe:
            left = a.budget_s - (time.perf_counter() - t_start)
            add_mpe(summary["rows"], max_cats=a.mpe_max_cats, repeats=a.repeats, budget_s=left)
            for r in summary["rows"]:
                print(json.dumps(r), flush=True)
    rows = summary["rows"]
    if a.what == "profile":
        print(f"{'stage':50s} {'cats':>6s} {'us/env-step':>12s} {'share':>6s}")
        for r in rows:
            print(f"{r['stage']:50s} {r['n_cats']:6d} {r['s_per_env_step'] * 1e6:12.2f} "
                  f"{r['share_of_full_step']:6.2f}")
    elif a.what == "steps":
        summary["exponent"] = fit_exponent([r["n_cats"] for r in rows], [r["best_s"] for r in rows])
        print(f"{'cats':>6s} {'mice':>6s} {'arena m':>8s} {'agent-steps/s':>14s} {'us/agent-step':>14s}")
        for r in rows:
            mpe = (f" MPE {r['mpe_agent_steps_per_s']:.4g} ({r['ours_over_mpe']:.2f}x)"
                   if "ours_over_mpe" in r else "")
            print(f"{r['n_cats']:6d} {r['n_mice']:6d} {r['arena_m']:8.1f} {r['agent_steps_per_s']:14.4g} "
                  f"{r['us_per_agent_step']:14.3g}{mpe}")
        b = summary["exponent"]
        print(f"time per env-step ~ N^{b:.2f} on {summary['device']}" if b is not None
              else f"one size only: no exponent ({summary['device']})")
    else:
        print(f"{'N':>6s} {'grid ms':>9s} {'dense ms':>9s} {'grid/dense':>10s} {'overflow':>8s}")
        for r in rows:
            print(f"{r['n']:6d} {r['grid_s'] * 1e3:9.3f} {r['dense_s'] * 1e3:9.3f} "
                  f"{r['grid_over_dense']:10.2f} {r['overflow']:8d}")
        wins = [r["n"] for r in rows if r["grid_s"] < r["dense_s"]]
        summary["crossover_n"] = min(wins) if wins else None
        print(f"grid faster from N = {summary['crossover_n']} on {summary['device']}")
    if a.out:
        atomic_write_json(a.out, summary)


if __name__ == "__main__":
    main()
