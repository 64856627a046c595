"""``swarm-bench experiment {run,report,plan}``: thin command line over :mod:`swarm_bench.experiments`.

    swarm-bench experiment plan experiments/paper.toml            # list the runs, train nothing
    swarm-bench experiment run experiments/paper.toml --out runs/paper
    swarm-bench experiment report runs/paper                      # runs/paper/report/report.md
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench experiment``."""
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    for name, text in (("run", "train every cell not yet finished (resumes interrupted ones)"),
                       ("plan", "validate the file and list its runs and their status")):
        q = sub.add_parser(name, help=text, description=text)
        q.add_argument("file", help="experiment file (TOML), e.g. experiments/paper.toml")
        q.add_argument("--out", required=name == "run", help="output directory (run: required)")
        q.add_argument("--seeds", type=int, default=None, help="replace the file's seeds by 0..N-1")
        q.add_argument("--steps", type=int, default=None, help="replace the file's env steps per seed")
        if name == "run":
            q.add_argument("--cache-dir", default=None,
                           help="persistent JAX compilation cache (default OUT/jax-cache)")
            q.add_argument("--no-progress", action="store_true", help="no progress bars (log lines only)")
            q.add_argument("--shard", default=None, metavar="K/N",
                           help="run only every N-th run from the K-th (one process per GPU: "
                                "CUDA_VISIBLE_DEVICES=K ... --shard K/N)")
            q.add_argument("--jobs", default="auto", metavar="N|auto",
                           help="worker processes sharing the grid on this machine (they compile in "
                                "parallel); auto = half the cores (<= 8) with an NVIDIA GPU, else 1")
            q.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    q = sub.add_parser("report", help="write OUT/report/report.md, summary.json and figures",
                       description="write OUT/report/report.md, summary.json and figures")
    q.add_argument("out", help="the --out DIR of 'experiment run'")
    q.add_argument("--no-figures", action="store_true", help="tables only")
    q.add_argument("--refresh-references", action="store_true",
                   help="first recompute the random/greedy references of runs made with an older "
                        "reference policy (their cached reference_returns.json names another version)")


def run(args: argparse.Namespace) -> int:
    """Dispatch to the library; prints where the results are."""
    if args.action == "report":
        from swarm_bench.experiments.report import refresh_references, write_report

        if args.refresh_references:
            print(f"references: {refresh_references(args.out)} stale run(s) recomputed")
        print(f"report: {write_report(args.out, figures=not args.no_figures)}")
        return 0
    from swarm_bench.experiments.spec import load_plan

    plan = load_plan(args.file, seeds=args.seeds, env_steps=args.steps)
    if args.action == "plan":
        from swarm_bench.experiments.runner import ordered_runs, status

        for rid, cell in ordered_runs(plan):
            st = status(args.out, rid) if args.out else "todo"
            print(f"{st:8s} {rid}  {cell.rules:10s} {len(cell.seeds)} seeds x {cell.env_steps:,} steps  "
                  f"{dict(cell.task_overrides)}")
        steps = sum(len(c.seeds) * c.env_steps for _, c in ordered_runs(plan))
        print(f"{len(plan.runs())} runs for {len(plan.cells)} cells, {steps:,} env steps in all "
              "(seeds x steps)")
        return 0
    from swarm_bench.experiments.runner import ordered_runs, parse_shard, run_plan, shard_runs, status
    from swarm_bench.experiments.workers import parse_jobs, run_workers

    shard = parse_shard(args.shard)
    jobs = 1 if args.worker else parse_jobs(args.jobs)
    args.interrupt_hint = f"finished runs are kept: rerun the same command to continue ({args.out})"
    if jobs > 1:
        extra = [f"--{k.replace('_', '-')}={v}" for k, v in
                 (("seeds", args.seeds), ("steps", args.steps), ("cache_dir", args.cache_dir),
                  ("shard", args.shard)) if v is not None]
        rids = [rid for rid, _ in shard_runs(ordered_runs(plan), shard)]
        count = lambda: (sum(status(args.out, r) == "done" for r in rids), len(rids))  # noqa: E731
        rc = run_workers(args.file, args.out, jobs, extra, count_done=count)
        # A worker that failed left its runs unfinished: say so instead of reporting success.
        done, total = count()
        if rc or done < total:
            raise SystemExit(f"error: {total - done} of {total} runs unfinished (worker exit code {rc}); "
                             f"rerun the same command to continue them ({args.out})")
    else:
        run_plan(plan, args.out, progress=not args.no_progress, cache_dir=args.cache_dir, shard=shard,
                 claim=args.worker)
    print(f"done: {args.out} (next: swarm-bench experiment report {args.out})")
    return 0
