"""``swarm-bench list [--verbose]``: a table of the registered tasks."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench list``."""
    p.add_argument("--verbose", "-v", action="store_true",
                   help="also show the config hash, the Gymnasium id and the global state size")


def run(args: argparse.Namespace) -> int:
    """Print one row per task: id, agents, observation/action shapes, description."""
    from swarm_bench.registry import list_tasks

    rows = list_tasks()
    cols = ["id", "agents", "obs", "action"]
    if args.verbose:
        cols += ["state", "config_hash", "gym_id"]
    cols.append("description")
    table = []
    for r in rows:
        cells = {"id": r["id"], "agents": str(r["agents"]), "obs": str(r["obs_shape"]),
                 "action": r["action"], "state": str(r["global_state"]),
                 "config_hash": r["config_hash"], "gym_id": r["gym_id"],
                 "description": r["description"].splitlines()[0]}
        table.append([cells[c] for c in cols])
    widths = [max(len(c), *(len(t[i]) for t in table)) if table else len(c) for i, c in enumerate(cols)]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)).rstrip())
    for t in table:
        print("  ".join(v.ljust(w) for v, w in zip(t, widths, strict=True)).rstrip())
    return 0
