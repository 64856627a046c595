"""``swarm-bench eval``: evaluate a trained run directory or a scripted policy.

Two forms::

    swarm-bench eval RUN_DIR [--episodes 1000]
    swarm-bench eval TASK [key=value ...] --policy {random,greedy} --out DIR [--seeds 10]

The first loads the run with ``swarm_bench.baselines.load_policy`` and evaluates every
training seed on the same evaluation key set ``--eval-seed`` (so all seeds and all
algorithms face the same initial states), then (re)writes ``RUN_DIR/eval.json``. The
second evaluates a scripted policy on ``--seeds`` independent evaluation key sets
``eval_seed, eval_seed + 1, ...`` (standing in for training seeds, so the statistics are
computed the same way) and writes ``DIR/eval.json``. Task overrides (``key=value``)
must follow TASK directly. See :mod:`swarm_bench.evaluation` for the metrics and the
file layout, :mod:`swarm_bench.stats` for the intervals.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from typing import Any

# Kept here (not imported from swarm_bench.policies) so building the CLI parser stays
# free of JAX imports; make_policy validates the name.
_POLICY_NAMES = ("greedy", "random")
#: Largest evaluation key set index (keys derive from it as 31-bit data).
MAX_EVAL_SEED = 2**31 - 1
#: Metrics shown in the printed table, in this order (others follow alphabetically).
_TABLE_ORDER = ("team_return", "discounted_return", "catch_rate", "episode_length", "belief_error")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``swarm-bench eval``."""
    p.add_argument("target", metavar="RUN_DIR|TASK",
                   help="a run directory written by 'swarm-bench train', or a task id with --policy")
    p.add_argument("overrides", nargs="*", metavar="key=value",
                   help="task parameter overrides (only with --policy; put them right after TASK)")
    p.add_argument("--policy", default=None, metavar="{" + ",".join(_POLICY_NAMES) + "}",
                   help="evaluate this scripted policy on TASK instead of a run directory")
    p.add_argument("--episodes", type=int, default=1000, help="evaluation episodes per seed (default 1000)")
    p.add_argument("--out", default=None,
                   help="output directory for eval.json (required with --policy; RUN_DIR by default)")
    p.add_argument("--seeds", type=int, default=10,
                   help="scripted policies: independent evaluation key sets (default 10)")
    p.add_argument("--eval-seed", type=int, default=0,
                   help="index of the (first) evaluation key set (default 0)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount of discounted_return (default 0.99)")
    p.add_argument("--batch-size", type=int, default=None,
                   help="at most this many episodes in parallel (default: all of one seed)")
    p.add_argument("--n-boot", type=int, default=2000, help="bootstrap replicates (default 2000)")


def _check_common(args: argparse.Namespace) -> None:
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.n_boot < 1:
        raise ValueError(f"--n-boot must be >= 1, got {args.n_boot}")
    if args.batch_size is not None and args.batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
    if not 0.0 <= args.gamma <= 1.0:
        raise ValueError(f"--gamma must be in [0, 1], got {args.gamma}")
    # Evaluation key sets are folded into a PRNG key as unsigned 32-bit data; scripted
    # policies use --eval-seed .. --eval-seed + --seeds - 1.
    last = args.eval_seed + (max(args.seeds, 1) - 1 if args.policy is not None else 0)
    if args.eval_seed < 0 or last > MAX_EVAL_SEED:
        raise ValueError(f"--eval-seed must be an integer in [0, {MAX_EVAL_SEED}] (with --policy, also "
                         f"--eval-seed + --seeds - 1), got {args.eval_seed}; the boards use --eval-seed 0")


def run(args: argparse.Namespace) -> int:
    """Evaluate, write ``eval.json``, print a summary table; returns 0."""
    _check_common(args)
    if args.policy is not None:
        obj, path = _run_scripted(args)
    else:
        obj, path = _run_dir(args)
    print(format_summary(obj["summary"]))
    print(f"wrote {path}")
    return 0


def _run_scripted(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    import swarm_bench
    from swarm_bench import evaluation
    from swarm_bench.core.config import parse_cli_overrides
    from swarm_bench.policies import make_policy

    if args.policy not in _POLICY_NAMES:
        raise ValueError(f"unknown policy {args.policy!r}; choose one of {', '.join(_POLICY_NAMES)}")
    if args.out is None:
        raise ValueError("--policy needs --out DIR (where eval.json is written)")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if os.path.isdir(args.target):
        raise ValueError(f"{args.target!r} is a directory; with --policy give a task id "
                         "(see 'swarm-bench list')")
    if os.path.exists(os.path.join(args.out, "config.json")):
        # Its eval.json holds the training run's own evaluations (what 'submit' reads).
        raise ValueError(f"--out {args.out} is a training run directory; a scripted policy's eval.json "
                         "would replace the run's: give another --out")
    overrides = parse_cli_overrides(args.overrides)
    env = swarm_bench.make(args.target, **overrides)
    act_fn = make_policy(args.policy, env)
    runner = evaluation.make_evaluator(env, act_fn, gamma=args.gamma, batch_size=args.batch_size)
    key_sets = [args.eval_seed + i for i in range(args.seeds)]
    results = {i: {0: runner(None, evaluation.eval_keys(ks, args.episodes))}
               for i, ks in enumerate(key_sets)}
    meta = {
        "source": "scripted",
        "policy": args.policy,
        "config_hash": env.config_hash,
        "task_overrides": overrides,
        "task_config": _task_config(env),
        "episodes": args.episodes,
        "eval_seed": args.eval_seed,
        "eval_key_sets": {f"run_{i}": ks for i, ks in enumerate(key_sets)},
        "gamma": args.gamma,
        "n_agents": env.num_agents,
        "max_steps": env.cfg.max_steps,
    }
    path = os.path.join(args.out, "eval.json")
    obj = evaluation.write_eval_json(path, evaluation.ENV_NAME, env.task_id, args.policy, results, meta,
                                     n_boot=args.n_boot)
    return obj, path


def evaluate_run_dir(run_dir: str | os.PathLike, episodes: int = 1000, eval_seed: int = 0,
                     gamma: float = 0.99, batch_size: int | None = None) -> dict[str, Any]:
    """Evaluate the latest checkpoint of every seed of a run directory (what ``eval RUN_DIR`` does).

    Every seed runs the same ``episodes`` episodes of evaluation key set ``eval_seed``.
    Returns a dict with ``run_cfg`` (config.json), ``env``, ``params_by_seed``,
    ``step`` (env steps per seed the checkpoint was trained for), ``algo``,
    ``task_id``, ``config_hash`` and ``results`` (``{seed: evaluate() result}``, NumPy
    arrays over episodes). Writes nothing. ``ValueError`` for a missing or broken run.
    """
    from swarm_bench import evaluation

    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        raise ValueError(
            f"{run_dir!r} is not a directory. Give a run directory written by 'swarm-bench train', "
            "or a task id with --policy {random,greedy}"
        )
    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"{run_dir!r} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    try:
        with open(cfg_path) as fh:
            run_cfg = json.load(fh)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{cfg_path} is not valid JSON ({exc})") from None
    try:
        from swarm_bench.baselines import load_policy
    except ImportError as exc:
        raise RuntimeError("swarm_bench.baselines.load_policy is not available") from exc
    env, act_fn, params_by_seed, step = load_policy(run_dir)
    if not params_by_seed:
        raise ValueError(f"{run_dir!r} holds no trained parameters (no seeds)")
    runner = evaluation.make_evaluator(env, act_fn, gamma=gamma, batch_size=batch_size)
    keys = evaluation.eval_keys(eval_seed, episodes)
    results = {int(seed): runner(params, keys) for seed, params in sorted(params_by_seed.items())}
    return {
        "run_cfg": run_cfg,
        "env": env,
        "params_by_seed": params_by_seed,
        "step": int(step),
        "algo": _algo_name(run_cfg, run_dir),
        "task_id": str(run_cfg.get("task_id") or run_cfg.get("task") or env.task_id),
        "config_hash": getattr(env, "config_hash", ""),
        "results": results,
    }


def _run_dir(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    from swarm_bench import evaluation

    run_dir = args.target
    if args.overrides:
        raise ValueError("task overrides are only accepted with --policy; a run directory fixes its task")
    _check_run_dir_target(run_dir, args)  # before the evaluation: refuse early, not after minutes
    ev = evaluate_run_dir(run_dir, episodes=args.episodes, eval_seed=args.eval_seed, gamma=args.gamma,
                          batch_size=args.batch_size)
    env, run_cfg, step, params_by_seed = ev["env"], ev["run_cfg"], ev["step"], ev["params_by_seed"]
    algo, task_id, config_hash = ev["algo"], ev["task_id"], ev["config_hash"]
    path = os.path.join(args.out or run_dir, "eval.json")
    earlier = _earlier_steps(path, task_id, algo, config_hash, args)
    results = {}
    for seed, res in ev["results"].items():
        results[seed] = dict(earlier.get(seed, {}))
        results[seed][step] = res
    meta = {
        "source": "run_dir",
        "run_dir": os.path.abspath(run_dir),
        "config_hash": config_hash,
        "task_config": _task_config(env),
        "belief": bool(run_cfg.get("belief", False)),
        "episodes": args.episodes,
        "eval_seed": args.eval_seed,
        "eval_key_sets": {f"run_{int(s)}": args.eval_seed for s in params_by_seed},
        "gamma": args.gamma,
        "n_agents": env.num_agents,
        "max_steps": env.cfg.max_steps,
        "trained_steps": int(step),
    }
    import contextlib

    from swarm_bench.baselines.run import run_lock

    own = os.path.realpath(os.path.dirname(path)) == os.path.realpath(run_dir)
    # A training process writing the run owns its eval.json meanwhile.
    with run_lock(run_dir) if own else contextlib.nullcontext():
        obj = evaluation.write_eval_json(path, evaluation.ENV_NAME, task_id, algo, results, meta,
                                         n_boot=args.n_boot)
    return obj, path


def _check_run_dir_target(run_dir: str, args: argparse.Namespace) -> None:
    """``ValueError`` when evaluating ``run_dir`` would replace a training run's ``eval.json``.

    Another run directory as ``--out`` is refused; so is the run's own ``eval.json`` when
    it holds evaluations made another way (episodes, key set, gamma): those would be
    dropped, not merged (:func:`_earlier_steps`).
    """
    out = args.out or run_dir
    is_run = os.path.exists(os.path.join(out, "config.json"))
    if is_run and os.path.realpath(out) != os.path.realpath(run_dir):
        raise ValueError(f"--out {out} is another training run's directory; its eval.json belongs to that "
                         "run: give another --out")
    path = os.path.join(out, "eval.json")
    try:
        with open(path) as fh:
            meta = json.load(fh)["metadata"]
        made = (meta["episodes"], meta["eval_seed"], meta.get("gamma", 0.99))
    except (OSError, ValueError, KeyError, TypeError):
        return  # nothing readable to lose
    if is_run and made != (args.episodes, args.eval_seed, args.gamma):
        raise ValueError(f"{path} holds the run's evaluations made with {made[0]} episodes, eval seed "
                         f"{made[1]}, gamma {made[2]}; this evaluation differs and would replace them: write "
                         "it elsewhere with --out DIR (or evaluate with the same settings to add to them)")


def _earlier_steps(path: str, task_id: str, algo: str, config_hash: str,
                   args: argparse.Namespace) -> dict[int, dict[int, dict[str, list[float]]]]:
    """Evaluation steps already in ``path`` (written during training) to keep.

    Only kept when they were made the same way (same task config hash, episodes,
    evaluation key set and gamma); the step being re-evaluated is replaced. Returns
    ``{seed: {step: metric lists}}``, empty when there is nothing compatible.
    """
    try:
        with open(path) as fh:
            old = json.load(fh)
        meta = old["metadata"]
        runs = old[_env_name()][task_id][algo]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    same = (meta.get("config_hash") == config_hash and meta.get("episodes") == args.episodes
            and meta.get("eval_seed") == args.eval_seed and meta.get("gamma", 0.99) == args.gamma)
    if not same or not isinstance(runs, dict):
        return {}
    out: dict[int, dict[int, dict[str, list[float]]]] = {}
    for run_name, run in runs.items():
        if not (run_name.startswith("run_") and run_name[4:].isdigit()):
            continue
        for step_name, metrics in run.items():
            if step_name.startswith("step_") and step_name[5:].isdigit() and isinstance(metrics, dict):
                lists = {k: v for k, v in metrics.items() if k != "step_count"}
                out.setdefault(int(run_name[4:]), {})[int(step_name[5:])] = lists
    return out


def _env_name() -> str:
    """Top-level environment name of ``eval.json`` (imported lazily: no JAX at parse time)."""
    from swarm_bench.evaluation import ENV_NAME

    return ENV_NAME


def _task_config(env: Any) -> dict[str, Any] | None:
    """The env's resolved task parameters as a plain dict (None if it has no dataclass cfg)."""
    cfg = getattr(env, "cfg", None)
    return dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else None


def _algo_name(run_cfg: dict[str, Any], run_dir: str) -> str:
    """Algorithm name from the run's config.json (``algo`` or ``algorithm``)."""
    for key in ("algo", "algorithm"):
        if isinstance(run_cfg.get(key), str) and run_cfg[key]:
            return run_cfg[key]
    return os.path.basename(os.path.normpath(run_dir))


def format_summary(summary: dict[str, dict[str, Any]]) -> str:
    """Plain-text table: metric, mean, IQM, 95% CI of the mean, seeds x episodes."""
    names = [m for m in _TABLE_ORDER if m in summary]
    names += sorted(m for m in summary if m not in names)
    rows = [("metric", "mean", "IQM", "95% CI", "seeds x episodes")]
    for m in names:
        s = summary[m]
        per_seed = s["n_episodes"] // max(s["n_seeds"], 1)
        rows.append((m, f"{s['mean']:.4g}", f"{s['iqm']:.4g}",
                     f"[{s['ci95'][0]:.4g}, {s['ci95'][1]:.4g}]", f"{s['n_seeds']} x {per_seed}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append("team_return / discounted_return: summed over all agents; return_agent_<i>: agent i alone")
    return "\n".join(lines)
