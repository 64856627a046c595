"""``swarm-bench render``: a video (MP4, GIF) or a still (PNG, SVG, PDF) of a trained or scripted policy.

::

    swarm-bench render RUN_DIR [--policy trained|random|greedy] --out episode.mp4
    swarm-bench render TASK [key=value ...] [--policy greedy|random] --out episode.gif
                       [--episodes K] [--agent I] [--size PX] [--fps F] [--seed S]

A run directory defaults to its trained policy (``--run-seed`` picks the training seed);
a task id defaults to the greedy chase. ``--agent I`` draws agent I's belief beside the
truth (belief runs, or a task with ``--belief``; videos only). The format follows ``--out``'s
extension (see :mod:`swarm_bench.rendering.video` and :mod:`swarm_bench.rendering.still`);
the packages it needs are checked before the rollout starts. The work is
:func:`swarm_bench.rendering.episodes.render_episodes`.
"""

from __future__ import annotations

import argparse
import os

_POLICIES = ("trained", "random", "greedy")
#: Caps of the options that size the work: a typo's extra zeros is a one-line refusal, not
#: minutes of rollout and gigabytes of frames. ``--max-steps`` is capped by the task itself.
MAX_EPISODES = 100
MAX_FRAMES = 20_000
MAX_SIZE = 2048
DEFAULT_SIZE = 480


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench render``."""
    p.add_argument("target", metavar="RUN_DIR|TASK",
                   help="a run directory of 'swarm-bench train' or a task id")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="task overrides (TASK only)")
    p.add_argument("--out", required=True,
                   help="output file: .mp4 or .gif (a video of every frame, with the belief panel for "
                        "beliefs), or .png, .svg or .pdf (a still: 6 evenly spaced states in a 3 x 2 "
                        "grid with one legend; no belief panel)")
    p.add_argument("--policy", default=None, choices=_POLICIES,
                   help="trained (default for RUN_DIR), greedy (default for TASK) or random")
    p.add_argument("--episodes", type=int, default=1,
                   help=f"episodes, one after another (default 1, at most {MAX_EPISODES})")
    p.add_argument("--agent", type=int, default=None,
                   help="draw this agent's belief beside the truth (belief runs or --belief)")
    p.add_argument("--belief", action="store_true", help="TASK only: wrap the task with beliefs")
    p.add_argument("--run-seed", type=int, default=None,
                   help="RUN_DIR: which training seed acts (default: first)")
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes' initial states (default 0)")
    p.add_argument("--size", type=int, default=None,
                   help=f"videos: board side in pixels (default {DEFAULT_SIZE}, at most {MAX_SIZE}); stills "
                        "are drawn at the paper's figure size")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="cut each episode after this many steps (at most the task's own max_steps)")


def _policy_for(args: argparse.Namespace):
    """``(env, act_fn, params)`` of the target and policy named on the command line."""
    import swarm_bench
    from swarm_bench.policies import make_policy

    if os.path.isdir(args.target):
        if args.overrides or args.belief:
            raise ValueError("a run directory fixes its task: drop the key=value overrides and --belief")
        from swarm_bench.baselines import load_policy

        policy = load_policy(args.target, seed=args.run_seed)
        if (args.policy or "trained") == "trained":
            return policy.env, policy.act_fn, policy.params
        return policy.env, make_policy(args.policy, policy.env), None
    if args.policy == "trained":
        raise ValueError(f"--policy trained needs a run directory; {args.target!r} is not one "
                         "(use --policy greedy or random with a task id)")
    if args.run_seed is not None:
        raise ValueError("--run-seed picks a training seed of a run directory; a task id has none")
    from swarm_bench.core.config import parse_cli_overrides

    env = swarm_bench.make(args.target, belief=args.belief, **parse_cli_overrides(args.overrides))
    return env, make_policy(args.policy or "greedy", env), None


def _check_length(args: argparse.Namespace, env, still: bool) -> None:
    """``ValueError`` when ``--max-steps`` passes the task's own episode limit, or a video's
    frames (``--episodes`` x steps) pass :data:`MAX_FRAMES`."""
    from swarm_bench.core import numbers

    limit = int(getattr(env, "cfg", env).max_steps)
    if args.max_steps is not None and args.max_steps > limit:
        raise ValueError(f"--max-steps {numbers.shown(args.max_steps)} is past {env.task_id}'s own "
                         f"episode limit (max_steps {limit}); "
                         f"give at most {limit}, or leave it out")
    frames = args.episodes * (args.max_steps or limit)
    if not still and frames > MAX_FRAMES:
        raise ValueError(f"--episodes {args.episodes} x {args.max_steps or limit} steps is up to {frames:,} "
                         f"frames; a video holds at most {MAX_FRAMES:,}: give fewer --episodes or "
                         "--max-steps")


def run(args: argparse.Namespace) -> int:
    """Write the requested video and print what was written."""
    from swarm_bench.rendering.deps import MissingRenderDependency, check_output
    from swarm_bench.rendering.gl import NoGLBackend
    from swarm_bench.rendering.still import STILL_FORMATS

    try:  # the format and its writer packages first: a missing one costs a second, not the rollout
        ext = check_output(args.out)
    except MissingRenderDependency as exc:
        raise ValueError(str(exc)) from None
    if ext in STILL_FORMATS and args.belief:
        stem = os.path.splitext(args.out)[0]
        raise ValueError(f"--belief draws a belief panel beside the truth, which stills "
                         f"({', '.join(STILL_FORMATS)}) do not have; write {stem}.gif or .mp4 for beliefs")

    if ext in STILL_FORMATS and args.size is not None:
        raise ValueError(f"--size sets a video's board side; stills ({', '.join(STILL_FORMATS)}) "
                         "are drawn at "
                         "the paper's figure size: drop --size, or write a .mp4 or .gif")
    from swarm_bench.core import numbers

    for flag, value, low, high in (("--episodes", args.episodes, 1, MAX_EPISODES),
                                   ("--size", args.size, 32, MAX_SIZE),
                                   ("--max-steps", args.max_steps, 1, None)):
        if value is not None and (value < low or (high is not None and value > high)):
            raise ValueError(f"{flag} must be " + (f"in [{low}, {high}]" if high else f">= {low}")
                             + f", got {numbers.shown(value)}")
    from swarm_bench.rendering.episodes import render_episodes

    env, act_fn, params = _policy_for(args)
    _check_length(args, env, still=ext in STILL_FORMATS)  # before any rollout
    try:
        info = render_episodes(env, act_fn, params, args.out, args.episodes, args.seed, args.agent,
                               args.size or DEFAULT_SIZE, args.fps, args.max_steps)
    except (MissingRenderDependency, NoGLBackend) as exc:  # environment problems: one line, the fix
        raise ValueError(str(exc)) from None
    print(f"wrote {args.out}: {info['frames']} frames of {env.task_id} (episode lengths {info['lengths']}); "
          f"rollout {info['rollout_s']:.1f} s, render {info['render_s']:.1f} s, "
          f"write {info['write_s']:.1f} s")
    return 0
