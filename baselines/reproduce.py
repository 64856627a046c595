"""Reproduce the results table of ``docs/baselines.md``.

Trains every algorithm on every task with ``swarm-bench train`` (seeds vmapped in one
process), evaluates the scripted random and greedy policies with ``swarm-bench eval``
on the same evaluation keys, and writes a Markdown table of the final evaluation
(team return = sum over agents; mean, IQM and 95% bootstrap interval over seeds)::

    python -m swarm_bench.baselines.reproduce --out runs/table --seeds 5 \
        --steps catmouse-grid-v0=300000 --table runs/table/results.md

Every run directory stays under ``--out`` for inspection (``swarm-bench eval RUN_DIR``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from swarm_bench.core.io import atomic_write_text

TASKS = ("catmouse-grid-v0", "lumberjacks-grid-v0", "catmouse-continuous-v0")
ALGOS = ("ppo", "ippo", "ippo-belief", "mappo")
POLICIES = ("random", "greedy")


def _row(name: str, summary: dict, budget: str, wall: float, device: str) -> str:
    tr = summary["team_return"]
    lo, hi = tr["ci95"]
    catch = summary.get("catch_rate", {}).get("mean", float("nan"))
    disc = summary.get("discounted_return", {}).get("mean", float("nan"))
    return (f"| {name} | {tr['mean']:.1f} | {tr['iqm']:.1f} | [{lo:.1f}, {hi:.1f}] | {disc:.1f} | "
            f"{catch:.2f} | {budget} | {wall:.0f} s | {device} |")


def run_all(out: Path, seeds: int, steps: dict[str, int], episodes: int,
            tasks: tuple[str, ...], algos: tuple[str, ...]) -> str:
    """Train/evaluate everything into ``out``; returns the Markdown table."""
    import jax

    from swarm_bench.cli import main

    device = jax.devices()[0].device_kind
    lines = []
    for task in tasks:
        lines += [f"\n### {task}\n",
                  "| policy | team return (mean) | IQM | 95% CI | discounted | catch rate | budget/seed "
                  "| wall-clock | device |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for policy in POLICIES:
            d = out / f"{task}-{policy}"
            t0 = time.time()
            rc = main(["eval", task, "--policy", policy, "--episodes", str(episodes),
                       "--seeds", str(seeds), "--out", str(d)])
            if rc != 0:
                raise RuntimeError(f"eval {task} {policy} failed (exit {rc})")
            summary = json.loads((d / "eval.json").read_text())["summary"]
            lines.append(_row(policy, summary, "-", time.time() - t0, device))
        for algo in algos:
            d = out / f"{task}-{algo}"
            t0 = time.time()
            rc = main(["train", task, "--algo", algo, "--seeds", str(seeds), "--steps", str(steps[task]),
                       "--eval-episodes", str(episodes), "--eval-every", str(steps[task]),
                       "--no-progress", "--out", str(d)])
            if rc != 0:
                raise RuntimeError(f"train {task} {algo} failed (exit {rc})")
            summary = json.loads((d / "eval.json").read_text())["summary"]
            lines.append(_row(algo, summary, f"{steps[task]:,}", time.time() - t0, device))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m swarm_bench.baselines.reproduce")
    p.add_argument("--out", default="runs/table", help="folder for all run directories")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--episodes", type=int, default=200, help="evaluation episodes per seed")
    p.add_argument("--steps", nargs="*", default=[], metavar="TASK=N",
                   help="env steps per seed for a task (default 300000 for every task)")
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--algos", default=",".join(ALGOS))
    p.add_argument("--table", default=None, help="write the Markdown table here (default OUT/results.md)")
    args = p.parse_args(argv)
    tasks = tuple(t for t in args.tasks.split(",") if t)
    steps = {t: 300_000 for t in tasks}
    for item in args.steps:
        task, _, n = item.partition("=")
        if task not in steps or not n.isdigit():
            p.error(f"--steps {item!r}: expected TASK=N with TASK one of {', '.join(tasks)}")
        steps[task] = int(n)
    out = Path(args.out)
    table = run_all(out, args.seeds, steps, args.episodes, tasks, tuple(args.algos.split(",")))
    atomic_write_text(args.table or out / "results.md", table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
