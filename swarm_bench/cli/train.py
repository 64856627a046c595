"""``swarm-bench train``: train a PPO-family baseline on a task, many seeds in one process.

::

    swarm-bench train TASK [key=value ...] [--algo ippo] [--seeds N] [--steps S] [--out DIR]
                      [--eval-every K] [--eval-episodes E] [--video]
    swarm-bench train --resume DIR

``key=value`` overrides (written right after TASK) go to the task config when the key is a task parameter
(``n_cats=3``) and to the algorithm config when it is an algorithm parameter
(``lr=3e-4``); prefix ``task.`` or ``algo.`` to be explicit. ``--steps`` counts env
steps per seed. Seeds ``--seed, --seed + 1, ...`` train in parallel (``vmap``). The run
directory (default ``runs/<task>-<algo>-<timestamp>``) is described in
:mod:`swarm_bench.baselines.run_dir`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from swarm_bench.baselines.config import ALGORITHMS as _BASELINE_ALGORITHMS
from swarm_bench.baselines.config import DEFAULT_STEPS_ACCEL, DEFAULT_STEPS_CPU

#: Algorithm names, from the baselines' table (``ppo-joint``: the paper's joint-action PPO).
ALGOS = tuple(_BASELINE_ALGORITHMS)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench train``."""
    p.add_argument("task", nargs="?", default=None, help="task id, e.g. catmouse-grid-v0")
    p.add_argument("overrides", nargs="*", metavar="key=value",
                   help="task (n_cats=3) or algorithm (lr=3e-4) overrides, right after TASK; "
                        "prefix task./algo. if ambiguous")
    # Defaults are None so that --resume can tell a flag given (checked against the run) from one left out.
    p.add_argument("--algo", default=None, choices=ALGOS, help="algorithm (default ippo)")
    p.add_argument("--seeds", type=int, default=None, help="number of seeds trained in parallel (default 1)")
    p.add_argument("--seed", type=int, default=None, help="first seed (default 0)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"env steps per seed (default {DEFAULT_STEPS_ACCEL:,} on a GPU, "
                        f"{DEFAULT_STEPS_CPU:,} on CPU)")
    p.add_argument("--out", default=None, help="run directory (default runs/<task>-<algo>-<timestamp>)")
    p.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the run in DIR from its last checkpoint; with --steps S, extend it to S "
                        "env steps per seed")
    p.add_argument("--eval-every", type=int, default=None,
                   help="evaluate every K env steps per seed (default: about 10 evaluations)")
    p.add_argument("--eval-episodes", type=int, default=None,
                   help="deterministic evaluation episodes per seed (default 100; 0 disables)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (log lines only)")
    p.add_argument("--logger", action="append", default=None, metavar="{csv,tensorboard,wandb}",
                   help="also log metrics (and the --video) to CSV (scalars.csv), TensorBoard "
                        "(<run>/tensorboard) or Weights & Biases; repeat or comma-separate for several")
    p.add_argument("--video", action="store_true",
                   help="after training, write one episode of the final policy to RUN_DIR/rollout.mp4 "
                        "(needs the render extra: imageio and imageio-ffmpeg, in requirements/run.lock; "
                        "checked before training starts)")
    g = p.add_argument_group("devices and hosts (data parallel; see docs/usage.md)")
    g.add_argument("--devices", type=int, default=None,
                   help="spread the run over the first N devices (default: all devices of all hosts)")
    g.add_argument("--split", default="envs", choices=("envs", "seeds"),
                   help="what is split across devices: each seed's env batch (default) or whole seeds")
    g.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                   help="multi-host: address of process 0 (or SWARM_BENCH_COORDINATOR)")
    g.add_argument("--num-processes", type=int, default=None,
                   help="multi-host: number of processes, one per host (or SWARM_BENCH_NUM_PROCESSES)")
    g.add_argument("--process-id", type=int, default=None,
                   help="multi-host: this process's index (or SWARM_BENCH_PROCESS_ID)")


def _check_args(args: argparse.Namespace) -> None:
    from swarm_bench.core import numbers

    if args.devices is not None and args.devices < 1:
        raise ValueError(f"--devices must be >= 1, got {args.devices}")
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {numbers.shown(args.steps)}")
    if args.resume is not None:
        if args.task is not None or args.overrides:
            raise ValueError("--resume DIR takes its task, algorithm and overrides from DIR/config.json; "
                             "do not also give TASK or key=value")
        if args.out is not None:
            raise ValueError(f"--resume {args.resume} continues the run in place; drop --out {args.out} (or "
                             "train a new run into it without --resume)")
        return  # --algo, --seeds, ... are checked against the run's config.json (_check_resume)
    args.algo = args.algo or "ippo"
    args.seeds = 1 if args.seeds is None else args.seeds
    args.seed = 0 if args.seed is None else args.seed
    args.eval_episodes = 100 if args.eval_episodes is None else args.eval_episodes
    if args.task is None:
        raise ValueError("give a TASK (see 'swarm-bench list') or --resume DIR")
    from swarm_bench.baselines.create_run import MAX_SEEDS

    if not 1 <= args.seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be in [1, {MAX_SEEDS}] (they train in one program), got "
                         f"{numbers.shown(args.seeds)}; split more seeds over several runs")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    if args.eval_every is not None and args.eval_every < 1:
        raise ValueError(f"--eval-every must be >= 1, got {args.eval_every}")
    if args.eval_episodes < 0:
        raise ValueError(f"--eval-episodes must be >= 0, got {args.eval_episodes}")


def _placement(args: argparse.Namespace, num_envs: int | None, num_seeds: int | None):
    from swarm_bench.baselines.parallel import make_placement

    return make_placement(args.devices, args.split, num_envs=num_envs, num_seeds=num_seeds)


def run(args: argparse.Namespace) -> int:
    """Train (or resume) and print where the run directory is."""
    _check_args(args)
    if args.video:  # the MP4 writer before training, not after it
        from swarm_bench.rendering.deps import MissingRenderDependency, check_output

        try:
            check_output("rollout.mp4", "--video")
        except MissingRenderDependency as exc:
            raise ValueError(str(exc)) from None
    from swarm_bench.baselines.parallel import initialize_distributed

    # Before anything touches a device: a multi-host run must see every host's devices.
    initialize_distributed(args.coordinator, args.num_processes, args.process_id)
    from swarm_bench.baselines.loggers import make_loggers

    progress = not args.no_progress
    logger_names = _logger_names(args.logger)
    opened = []  # the loggers, once made (closed below, after the video)

    def loggers_for(run_dir: Path, run_cfg: dict, resume_step: int | None):
        opened.append(make_loggers(logger_names, run_dir, run_cfg, resume_step))
        return opened[-1]

    try:
        return _train(args, progress, logger_names, opened, loggers_for)
    finally:
        for lg in opened:  # also on Ctrl-C and errors: the logger files are complete up to there
            lg.close()


def _train(args: argparse.Namespace, progress: bool, logger_names: list[str], opened: list,
           loggers_for) -> int:
    """The body of :func:`run` (start or resume, then the video); ``opened`` loggers are closed by it."""
    from swarm_bench.baselines.driver import resume_run, start_run

    if args.resume is not None:
        run_dir = args.run_dir = Path(args.resume)  # args.run_dir: read by swarm_bench.cli.dispatch on errors
        args.interrupt_hint = (f"its last checkpoint is kept: continue with "
                               f"'swarm-bench train --resume {run_dir}'")
        if not run_dir.is_dir():
            raise ValueError(f"--resume {run_dir}: no such run directory")
        from swarm_bench.baselines.run_dir import read_run_config

        run_cfg = read_run_config(run_dir)
        _check_resume(args, run_dir, run_cfg)
        seeds = len(run_cfg["seeds"])
        resume_run(run_dir, progress=progress, total_steps=args.steps,
                   placement=_placement(args, run_cfg["algo_config"].get("num_envs"), seeds),
                   loggers=(lambda step: loggers_for(run_dir, run_cfg, step)) if logger_names else None)
        run_cfg = read_run_config(run_dir)  # --steps may have extended it
    else:
        from swarm_bench.baselines.create_run import prepare_run
        from swarm_bench.core.config import parse_cli_overrides

        seeds = list(range(args.seed, args.seed + args.seeds))
        run_dir, run_cfg, env, setup = prepare_run(
            args.task, parse_cli_overrides(args.overrides), args.algo, seeds, total_steps=args.steps,
            eval_every=args.eval_every, eval_episodes=args.eval_episodes, devices=args.devices,
            split=args.split, out=args.out)
        # Read by swarm_bench.cli.dispatch on errors (out of memory: what fits); the config too,
        # since a run that fails before training removes its directory again.
        args.run_dir, args.run_cfg = run_dir, run_cfg
        # Read by swarm_bench.cli.dispatch on Ctrl-C: checkpoints are atomic, so resuming is safe.
        args.interrupt_hint = (f"its last checkpoint (if one was written) is kept: continue with "
                               f"'swarm-bench train --resume {run_dir}'")
        from swarm_bench.baselines.run_dir import seeds_text

        steps = setup.num_updates * setup.steps_per_update
        rounded = (f" (--steps {run_cfg['total_steps']:,} rounded up to whole updates)"
                   if steps != run_cfg["total_steps"] else "")
        # Printed once --out is accepted (prepare_run checks it first): never a banner, then a refusal.
        print(f"training {run_cfg['algo']} on {run_cfg['task_id']} (hash {run_cfg['task_config_hash']}), "
              f"seeds {seeds_text(run_cfg['seeds'])}, {setup.num_updates} updates x {setup.steps_per_update} "
              f"steps = {steps:,} steps per seed{rounded}, {run_cfg['device']} -> {run_dir}")
        start_run(run_dir, run_cfg, env, setup, progress=progress,
                  loggers=(lambda step: loggers_for(run_dir, run_cfg, step)) if logger_names else None)
    print(f"done: {run_dir}")
    from swarm_bench.baselines.curves import reference_line

    line = reference_line(run_dir)
    if line:  # the trained policy beside greedy and random, so a user sees where it stands
        print(f"final evaluation: {line}")
    if args.video:
        from swarm_bench.baselines.video import write_run_video

        video = write_run_video(run_dir)
        for lg in opened:
            lg.video(int(run_cfg["num_updates"]) * int(run_cfg["steps_per_update"]), video)
    return 0


def _check_resume(args: argparse.Namespace, run_dir: Path, run_cfg: dict) -> None:
    """``ValueError`` (one line) for a flag given with ``--resume`` that conflicts with the run's
    ``config.json``: a resume continues the same run, so a different algorithm, seed count,
    first seed or evaluation setting is refused, never ignored (``--steps`` extends the run)."""
    have = {"--algo": run_cfg["algo"], "--seeds": len(run_cfg["seeds"]), "--seed": run_cfg["seeds"][0],
            "--eval-every": run_cfg["eval_every"], "--eval-episodes": run_cfg["eval_episodes"]}
    given = {"--algo": args.algo, "--seeds": args.seeds, "--seed": args.seed, "--eval-every": args.eval_every,
             "--eval-episodes": args.eval_episodes}
    from swarm_bench.core import numbers

    for flag, value in given.items():
        if value is not None and value != have[flag]:
            raise ValueError(f"{flag} {numbers.shown(value) if isinstance(value, int) else value} "
                             "conflicts with the run "
                             f"in {run_dir} ({flag} {have[flag]}, its config.json); a resume continues that "
                             f"run: drop {flag}, or train a new run with --out")


def _logger_names(values: list[str] | None) -> list[str]:
    """``--logger`` values (repeated and/or comma-separated), checked against LOGGERS."""
    from swarm_bench.baselines.loggers import LOGGERS

    names = [n.strip() for v in values or () for n in v.split(",") if n.strip()]
    bad = [n for n in names if n not in LOGGERS]
    if bad:
        raise ValueError(f"unknown --logger {', '.join(map(repr, bad))}; choose from {', '.join(LOGGERS)}")
    return names
