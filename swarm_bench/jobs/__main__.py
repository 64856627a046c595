"""``python -m swarm_bench.jobs experiment FILE --state S --out O [--budget-s B]`` (docs/gpu-jobs.md)."""

from __future__ import annotations

import argparse
import sys

from swarm_bench.jobs.experiment import run_job


def main(argv: list[str] | None = None) -> int:
    """Parse the job's command line and run it; the exit code."""
    p = argparse.ArgumentParser(prog="python -m swarm_bench.jobs", description=__doc__)
    sub = p.add_subparsers(dest="kind", required=True)
    q = sub.add_parser("experiment", help="one run of an experiment job (paper, flagship, swarm-train)")
    q.add_argument("file", help="experiment file, e.g. experiments/paper.toml")
    q.add_argument("--state", default=None, help="the state folder the previous run left (may be empty)")
    q.add_argument("--out", required=True, help="output folder: next state, report, summary, log")
    q.add_argument("--budget-s", type=float, default=480.0,
                   help="seconds of training before the grid is stopped and packed (default 480: the "
                        "whole run, setup and packing included, stays under 9 minutes)")
    q.add_argument("--jobs", default="auto", help="worker processes of 'experiment run' (default auto)")
    q.add_argument("--seeds", type=int, default=None, help="toy runs: replace the file's seeds by 0..N-1")
    q.add_argument("--steps", type=int, default=None, help="toy runs: replace the file's env steps")
    q.add_argument("--work", default=None, help="work folder (default /tmp/swarm-bench-job-NAME; emptied)")
    q.add_argument("--name", default="experiment", help="the job's name in its lines")
    a = p.parse_args(argv)
    if not 1 <= a.budget_s <= 3600:
        p.error(f"--budget-s {a.budget_s}: give 1..3600 seconds (a job run is at most 9 minutes)")
    try:
        return run_job(a.file, a.state, a.out, a.budget_s, a.jobs, a.seeds, a.steps, a.work, a.name)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
