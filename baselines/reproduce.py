"""Reproduce the results table of ``docs/baselines.md``.

Trains every algorithm on every task as ``swarm-bench train`` does (seeds vmapped in one
process), evaluates the scripted random and greedy policies as ``swarm-bench eval`` does
on the same evaluation keys, and writes a Markdown table of the final evaluation
(team return = sum over agents; mean, IQM and 95% bootstrap interval over seeds)::

    python -m swarm_bench.baselines.reproduce --out runs/table --seeds 5 \
        --steps catmouse-grid-v0=300000 --table runs/table/results.md

Every run directory stays under ``--out`` for inspection (``swarm-bench eval RUN_DIR``).
A run directory that already holds the finished run of the same task, algorithm, seeds
and budget is reused, not retrained (training is deterministic for a seed and device).

The leaderboard's baseline entries are made by the same command with ``--submit``: after
the table, each algorithm's runs on the board's tasks become one submission
``<submit>/<date>_<algo>/`` (final policies re-evaluated with the board's protocol,
parameters as safetensors)::

    python -m swarm_bench.baselines.reproduce --out runs/table --seeds 5 \
        --submit leaderboard/submissions --board swarm-300k --date 20261214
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
#: Where the baselines' code lives (the ``code.url`` of their leaderboard entries).
REPO_URL = "https://github.com/swarm-bench/swarm-bench"
#: Envs per seed: the CPU default, fixed so a GPU reproduces the same configuration (with
#: 300k steps, more envs would leave too few updates).
NUM_ENVS = 64
NAMES = {"ppo": "PPO (centralised)", "ippo": "IPPO", "ippo-belief": "IPPO with Belief", "mappo": "MAPPO"}


def within_budget(algo: str, budget: int) -> int:
    """The most env steps per seed <= ``budget`` that are whole updates of ``algo``'s config.

    The trainer rounds ``--steps`` up to whole updates; a leaderboard budget is a maximum.
    """
    from swarm_bench.baselines.config import algo_config

    batch = algo_config(algo, {"num_envs": NUM_ENVS}).batch_size
    if budget < batch:
        raise ValueError(f"budget {budget} is smaller than one update of {algo} ({batch} env steps)")
    return budget // batch * batch


def _finished(d: Path, task: str, algo: str, seeds: int, steps: int) -> bool:
    """True when ``d`` holds a finished run of exactly this task/algorithm/seeds/budget."""
    try:
        cfg = json.loads((d / "config.json").read_text())
        json.loads((d / "eval.json").read_text())
    except (OSError, ValueError):
        return False
    from swarm_bench.baselines.checkpoint import list_checkpoints

    ckpts = list_checkpoints(d / "checkpoints")
    done = bool(ckpts) and int(ckpts[-1].stem.split("_")[1]) >= int(cfg.get("num_updates", -1))
    return (done and cfg.get("task_id") == task and cfg.get("algo") == algo
            and cfg.get("seeds") == list(range(seeds)) and cfg.get("total_steps") == steps)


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

    from swarm_bench.baselines.create_run import prepare_run
    from swarm_bench.baselines.driver import start_run
    from swarm_bench.evaluation import evaluate_scripted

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
            summary = evaluate_scripted(task, policy, d, seeds=seeds, episodes=episodes)[0]["summary"]
            lines.append(_row(policy, summary, "-", time.time() - t0, device))
        for algo in algos:
            d = out / f"{task}-{algo}"
            budget = steps[task]
            steps_algo = within_budget(algo, budget)
            t0 = time.time()
            if _finished(d, task, algo, seeds, steps_algo):
                print(f"reusing the finished run {d}")
                summary = json.loads((d / "eval.json").read_text())["summary"]
                wall = json.loads((d / "metrics.jsonl").read_text().splitlines()[-1])["time_s"]
                lines.append(_row(algo, summary, f"{steps_algo:,}", wall, device))
                continue
            # What 'swarm-bench train TASK num_envs=64 --algo A --seeds N --steps S --eval-every S
            # --eval-episodes E --no-progress --out D' does.
            run_dir, run_cfg, env, setup = prepare_run(
                task, {"num_envs": NUM_ENVS}, algo, list(range(seeds)), total_steps=steps_algo,
                eval_every=steps_algo, eval_episodes=episodes, out=d)
            start_run(run_dir, run_cfg, env, setup, progress=False)
            summary = json.loads((d / "eval.json").read_text())["summary"]
            lines.append(_row(algo, summary, f"{steps_algo:,}", time.time() - t0, device))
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
    p.add_argument("--submit", default=None, metavar="DIR",
                   help="also write each algorithm's leaderboard submission into DIR")
    p.add_argument("--board", default="swarm-300k", help="board of the submissions (default swarm-300k)")
    p.add_argument("--date", default=None, help="submission date YYYYMMDD (default today)")
    p.add_argument("--commit", default=None, help="code commit of the entries (default: git HEAD)")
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
    if args.submit:
        submit_baselines(out, Path(args.submit), args.board, tuple(args.algos.split(",")), args.date,
                         args.commit)
    return 0


def submit_baselines(out: Path, dest: Path, board_name: str, algos: tuple[str, ...], date: str | None,
                     commit: str | None) -> list[Path]:
    """One leaderboard submission per algorithm from the run directories in ``out``."""
    import subprocess

    from swarm_bench.leaderboard.board import load_board
    from swarm_bench.leaderboard.submit import write_submission

    board = load_board(board_name)
    if commit is None:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                check=True).stdout.strip()
    folders = []
    for algo in algos:
        runs = [out / f"{task}-{algo}" for task in board.task_ids]
        folders.append(write_submission(
            runs, board, name=NAMES[algo], slug=algo, code_url=REPO_URL, commit=commit,
            licence="Apache-2.0", date=date, out=dest, force=True,
            description=f"swarm-bench's {NAMES[algo]} baseline with its default configuration "
                        f"(swarm_bench/baselines/configs/{algo}.toml), trained by "
                        "python -m swarm_bench.baselines.reproduce."))
    return folders


if __name__ == "__main__":
    raise SystemExit(main())
