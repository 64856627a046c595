"""``swarm-bench bench TASK``: parse the options, print the table of
:func:`swarm_bench.benchmarks.throughput.bench_task` and write ``--json``."""

from __future__ import annotations

import argparse
import datetime

from swarm_bench.benchmarks import throughput


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench bench``."""
    p.add_argument("task", help="task id, e.g. lumberjacks-grid-v0 (see `swarm-bench list`)")
    p.add_argument("overrides", nargs="*", metavar="key=value",
                   help="task parameter overrides, right after TASK (e.g. n_agents=3)")
    p.add_argument("--batch", default=throughput.DEFAULT_BATCHES,
                   help=f"comma-separated batch sizes (default {throughput.DEFAULT_BATCHES})")
    p.add_argument("--steps", type=int, default=100, help="steps per timed scan (default 100)")
    p.add_argument("--repeats", type=int, default=3,
                   help="timed runs per batch size, best counts (default 3)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    p.add_argument("--json", metavar="OUT", default=None, help="also write the results to this JSON file")
    p.add_argument("--full-reset", action="store_true",
                   help="evaluate a reset for every env at every step (vmap(AutoReset.step)) instead of "
                        "the compacted auto-reset, for A/B comparisons")


def _command_line(args: argparse.Namespace) -> str:
    """The equivalent ``swarm-bench bench`` command line (recorded in the JSON)."""
    parts = ["swarm-bench", "bench", args.task, *list(args.overrides or []), "--batch", str(args.batch),
             "--steps", str(args.steps), "--repeats", str(args.repeats), "--seed", str(args.seed)]
    if args.full_reset:
        parts.append("--full-reset")
    return " ".join(parts)


def run(args: argparse.Namespace) -> int:
    """Benchmark ``args.task`` and print the table (and write ``--json``)."""
    import jax

    from swarm_bench.core.config import parse_cli_overrides
    from swarm_bench.core.io import atomic_write_json

    batches = throughput.parse_batches(args.batch)
    overrides = parse_cli_overrides(list(args.overrides or []))
    results = throughput.bench_task(args.task, batches, steps=args.steps, repeats=args.repeats,
                         overrides=overrides, seed=args.seed, full_reset=args.full_reset)
    first = results[0]
    print(f"task {first['task']} (config {first['config_hash']}), {first['num_agents']} agents, "
          f"{args.steps} steps x best of {args.repeats}")
    print(f"device {first['device']} ({jax.default_backend()}), jax {first['jax_version']}, "
          f"host {throughput.host_cpu()}")
    print(throughput.format_table(results))
    if args.json:
        payload = {
            "task": first["task"],
            "config_hash": first["config_hash"],
            "device": first["device"],
            "backend": jax.default_backend(),
            "jax_version": first["jax_version"],
            "host_cpu": throughput.host_cpu(),
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "command": _command_line(args),
            "results": results,
        }
        atomic_write_json(args.json, payload)
        print(f"wrote {args.json}")
    return 0
