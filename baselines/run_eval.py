"""Evaluating a run directory: the compiled evaluator of a run's policy, evaluating its newest
checkpoint (:func:`evaluate_run_dir`, for the leaderboard) and writing ``eval.json``
(:func:`write_run_eval`, what ``swarm-bench eval RUN_DIR`` does). Where the file goes and
what it may replace is decided in :mod:`swarm_bench.evaluation` (``eval_settings``,
``check_eval_target``, ``earlier_steps``, the folder names)."""

from __future__ import annotations

import contextlib
import os
import warnings
from typing import Any

from swarm_bench.baselines.loading import make_act_fn
from swarm_bench.baselines.run_dir import is_locked, read_run_config, run_lock
from swarm_bench.baselines.train import Setup
from swarm_bench.baselines.transfer import load_policy_at, typed_overrides

_EVALUATORS: dict[tuple, Any] = {}


def run_evaluator(env, setup: Setup, batch_size: int | None = None):
    """The compiled deterministic evaluator ``runner(params, keys) -> metrics`` of a run's policy.

    Without ``batch_size`` one evaluator is kept per distinct run configuration
    (``train.fingerprint``), so training's periodic evaluations and the leaderboard's
    re-evaluations compile once; ``batch_size`` (episodes at once) builds a fresh one.
    """
    from swarm_bench import evaluation
    from swarm_bench.baselines.train import fingerprint

    if batch_size is not None:
        return evaluation.make_evaluator(env, make_act_fn(setup), batch_size=batch_size)
    key = fingerprint(setup)
    if key not in _EVALUATORS:
        _EVALUATORS.clear()
        _EVALUATORS[key] = evaluation.make_evaluator(env, make_act_fn(setup))
    return _EVALUATORS[key]


def evaluate_run_dir(run_dir: str | os.PathLike, episodes: int = 1000, eval_seed: int = 0,
                     gamma: float = 0.99, batch_size: int | None = None,
                     overrides: dict[str, Any] | None = None,
                     run_cfg: dict[str, Any] | None = None) -> dict[str, Any]:
    """Evaluate the latest checkpoint of every seed of a run directory (what ``eval RUN_DIR`` does).

    Every seed runs the same ``episodes`` episodes of evaluation key set ``eval_seed``.
    With ``overrides`` (task parameters) the unchanged policy runs on the task at those
    settings instead (:func:`.transfer.load_policy_at`; ``env`` is then that task).
    Returns a dict with ``run_cfg`` (config.json), ``env``, ``params_by_seed``,
    ``step`` (env steps per seed the checkpoint was trained for), ``algo``,
    ``task_id``, ``config_hash`` and ``results`` (``{seed: evaluate() result}``, NumPy
    arrays over episodes). ``run_cfg``: the run's config.json when the caller already
    read it (read once per evaluation). Writes nothing. ``ValueError`` for a missing or
    broken run.
    """
    from swarm_bench import baselines, evaluation

    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        raise ValueError(
            f"{run_dir!r} is not a directory. Give a run directory written by 'swarm-bench train', "
            "or a task id with --policy {random,greedy}"
        )
    if run_cfg is None:
        run_cfg = read_run_config(run_dir)
    if overrides:
        env, act_fn, params_by_seed, step = load_policy_at(run_dir, overrides, run_cfg)
    else:
        env, act_fn, params_by_seed, step = baselines.load_policy(run_dir)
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
        "algo": evaluation.algo_name(run_cfg, run_dir),
        "task_id": str(run_cfg.get("task_id") or run_cfg.get("task") or env.task_id),
        "config_hash": getattr(env, "config_hash", ""),
        "results": results,
    }


def write_run_eval(run_dir: str | os.PathLike, out: str | os.PathLike | None = None, episodes: int = 1000,
                   eval_seed: int = 0, gamma: float = 0.99, batch_size: int | None = None,
                   n_boot: int = 2000, overrides: dict[str, Any] | None = None,
                   warn=None) -> tuple[dict[str, Any], str]:
    """Evaluate a run directory (:func:`evaluate_run_dir`) and (re)write ``eval.json``.

    With ``overrides`` (task parameters, e.g. another swarm size: :func:`load_policy_at`)
    the file goes into ``out`` or by default ``RUN_DIR/<evaluation.transfer_dir_name(...)>/``, never
    into the run's own ``eval.json``, and its metadata records the overrides.

    The file goes into ``out``; by default into the run directory itself (under its
    lock), or, when the run's ``eval.json`` holds evaluations made with other settings
    (training evaluates 100 episodes), into ``RUN_DIR/<evaluation.other_eval_dir(...)>/``, so
    ``swarm-bench eval RUN_DIR`` always evaluates and never drops the training's record.
    Evaluation steps already in that file made the same way (task config hash,
    episodes, key set, gamma) are kept; the re-evaluated step is replaced. Returns
    ``(eval.json object, its path)``. ``ValueError`` for a bad setting, another run's
    directory as ``out``, or a run's own ``eval.json`` made another way (its
    evaluations would be dropped). ``warn(message)`` (default :func:`warnings.warn`) is told
    when the run is still being trained by another process.
    """
    from swarm_bench import evaluation

    evaluation.check_eval_settings(episodes, eval_seed, gamma, batch_size, n_boot)
    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        raise ValueError(
            f"{run_dir!r} is not a directory. Give a run directory written by 'swarm-bench train', "
            "or a task id with --policy {random,greedy}"
        )
    run_cfg = read_run_config(run_dir)  # once: everything below is handed this object
    made = evaluation.eval_settings(os.path.join(run_dir, "eval.json"))
    overrides = typed_overrides(run_cfg, overrides) if overrides else {}
    if overrides:
        if out is None:
            out = os.path.join(run_dir, evaluation.transfer_dir_name(overrides, episodes, eval_seed, gamma))
        elif os.path.realpath(out) == os.path.realpath(run_dir):
            default = os.path.join(run_dir,
                                   evaluation.transfer_dir_name(overrides, episodes, eval_seed, gamma))
            raise ValueError(f"--out {out} is the run itself: an evaluation with --override goes elsewhere "
                             f"(the run's eval.json holds its own task's results); drop --out for {default} "
                             "or give another directory")
    if out is None and made not in (None, (episodes, eval_seed, gamma)):
        # The run's eval.json holds evaluations made another way (training's 100 episodes):
        # rather than refuse (or drop them), this one gets a folder of its own in the run.
        out = os.path.join(run_dir, evaluation.other_eval_dir(episodes, eval_seed, gamma))
    target = os.fspath(out) if out is not None else run_dir
    # refuse early, not after minutes
    evaluation.check_eval_target(run_dir, target, episodes, eval_seed, gamma)
    if os.path.realpath(target) != os.path.realpath(run_dir) and is_locked(run_dir):
        # (Into the run itself the lock refuses it.) Evaluating a run mid-training is allowed, but
        # its newest checkpoint is not the final policy: say so.
        (warn or (lambda msg: warnings.warn(msg, stacklevel=3)))(
            f"{run_dir} is still being trained (another process holds its lock): this evaluates its newest "
            "checkpoint so far, not the final policy")
    ev = evaluate_run_dir(run_dir, episodes=episodes, eval_seed=eval_seed, gamma=gamma, batch_size=batch_size,
                          overrides=overrides, run_cfg=run_cfg)
    env, run_cfg, step, params_by_seed = ev["env"], ev["run_cfg"], ev["step"], ev["params_by_seed"]
    algo, task_id, config_hash = ev["algo"], ev["task_id"], ev["config_hash"]
    path = os.path.join(target, "eval.json")
    earlier = evaluation.earlier_steps(path, task_id, algo, config_hash, episodes, eval_seed, gamma)
    results = {}
    for seed, res in ev["results"].items():
        results[seed] = dict(earlier.get(seed, {}))
        results[seed][step] = res
    meta = {
        "source": "run_dir",
        "run_dir": os.path.abspath(run_dir),
        "config_hash": config_hash,
        "task_config": evaluation.task_config(env),
        "belief": bool(run_cfg.get("belief", False)),
        "episodes": episodes,
        "eval_seed": eval_seed,
        "eval_key_sets": {f"run_{int(s)}": eval_seed for s in params_by_seed},
        "gamma": gamma,
        "n_agents": env.num_agents,
        "max_steps": env.cfg.max_steps,
        "trained_steps": int(step),
    }
    if overrides:
        meta["task_overrides"] = {**run_cfg.get("task_overrides", {}), **overrides}
        meta["transfer"] = {"overrides": overrides, "trained_config_hash": run_cfg.get("task_config_hash"),
                            "trained_task_overrides": run_cfg.get("task_overrides", {})}
    own = os.path.realpath(target) == os.path.realpath(run_dir)
    # A training process writing the run owns its eval.json meanwhile.
    with run_lock(run_dir) if own else contextlib.nullcontext():
        obj = evaluation.write_eval_json(path, evaluation.ENV_NAME, task_id, algo, results, meta,
                                         n_boot=n_boot)
    return obj, path
