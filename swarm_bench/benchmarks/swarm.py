"""Swarm-scale harnesses (issue 27): the neighbour search against dense, and catmouse-swarm's
step cost per agent as the swarm grows.

``neighbours``: one jitted :func:`swarm_bench.core.neighbours.knn_grid` and one
:func:`~swarm_bench.core.neighbours.knn_dense` of ``N`` agents against themselves (``k``
nearest within radius 1, self excluded) at a fixed density (``N / L^2``), on ``batch``
worlds at once (vmapped), best of ``repeats``; the crossover is the smallest ``N`` where the
grid wins. ``steps``: ``Batched(AutoReset(catmouse-swarm))`` at 64, 256, 1024, 4096 cats per
world (mice: half as many; the arena grows to keep the density), uniform random actions in
a ``lax.scan``, reported as agent-steps/s (cats only) with the exponent ``b`` of the
least-squares fit ``time per env-step ~ N^b`` (``b = 1``: flat cost per agent)::

    python -m swarm_bench.benchmarks.swarm neighbours --sizes 16,64,256,1024,4096
    python -m swarm_bench.benchmarks.swarm steps --sizes 64,256,1024,4096 --batch 1 --out swarm.json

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


def fit_exponent(sizes: list[int], seconds: list[float]) -> float:
    """Slope ``b`` of the least-squares line ``log(seconds) = a + b log(size)``."""
    if len(sizes) < 2:
        return float("nan")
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
                task: str = "catmouse-swarm") -> list[dict[str, Any]]:
    """agent-steps/s of ``task`` at ``n_cats`` in ``sizes`` (``n_mice = n_cats // 2``)."""
    import swarm_bench
    from swarm_bench.core.wrappers import AutoReset, Batched

    rows = []
    for n in sizes:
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
    return rows


def add_mpe(rows: list[dict[str, Any]], *, max_cats: int = 1024, repeats: int = 3) -> None:
    """Add JaxMARL MPE ``simple_tag`` (same cats and mice, no obstacles, continuous actions,
    every output consumed) at each row's batch and steps, in this process, as
    ``mpe_agent_steps_per_s`` (cats only, as ours) and ``ours_over_mpe``; rows above
    ``max_cats`` (MPE's step is O(N^2) per world and its per-agent dicts trace slowly) or that
    fail (e.g. out of memory) get ``mpe_error`` instead."""
    from swarm_bench.benchmarks.bench_vs_mpe import bench_mpe

    for r in rows:
        if r["n_cats"] > max_cats:
            r["mpe_error"] = f"not run above {max_cats} cats"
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
    p.add_argument("what", choices=("neighbours", "steps"))
    p.add_argument("--sizes", default=None, help="comma-separated agent counts")
    p.add_argument("--batch", type=int, default=None, help="worlds per call (neighbours 8, steps 1)")
    p.add_argument("--steps", type=int, default=20, help="steps per timed scan (steps only)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="also write the rows to this JSON file")
    p.add_argument("--mpe", action="store_true", help="steps: also JaxMARL MPE simple_tag at each size")
    p.add_argument("--mpe-max-cats", type=int, default=1024, help="steps: largest size MPE is run at")
    a = p.parse_args(argv)
    if a.what == "neighbours":
        sizes = [int(s) for s in (a.sizes or "16,32,64,128,256,512,1024,2048,4096").split(",")]
        rows = bench_neighbours(sizes, batch=a.batch or 8, repeats=a.repeats)
    else:
        sizes = [int(s) for s in (a.sizes or "64,256,1024,4096").split(",")]
        rows = bench_steps(sizes, batch=a.batch or 1, steps=a.steps, repeats=a.repeats)
        if a.mpe:
            add_mpe(rows, max_cats=a.mpe_max_cats, repeats=a.repeats)
    for r in rows:
        print(json.dumps(r), flush=True)
    summary: dict[str, Any] = {"what": a.what, "device": str(jax.devices()[0].device_kind),
                               "backend": jax.default_backend(), "jax": jax.__version__, "rows": rows}
    if a.what == "steps":
        summary["exponent"] = fit_exponent([r["n_cats"] for r in rows], [r["best_s"] for r in rows])
        print(f"{'cats':>6s} {'mice':>6s} {'arena m':>8s} {'agent-steps/s':>14s} {'us/agent-step':>14s}")
        for r in rows:
            mpe = (f" MPE {r['mpe_agent_steps_per_s']:.4g} ({r['ours_over_mpe']:.2f}x)"
                   if "ours_over_mpe" in r else "")
            print(f"{r['n_cats']:6d} {r['n_mice']:6d} {r['arena_m']:8.1f} {r['agent_steps_per_s']:14.4g} "
                  f"{r['us_per_agent_step']:14.3g}{mpe}")
        print(f"time per env-step ~ N^{summary['exponent']:.2f} on {summary['device']}")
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
