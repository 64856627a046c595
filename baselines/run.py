"""Run directories: what ``swarm-bench train`` writes, and how to load a trained policy.

A run directory holds::

    config.json          task id, config hash, task overrides + resolved params, belief flag,
                         algorithm name + full config, seeds, budget, versions, device
    metrics.jsonl        one JSON line per train chunk (per-seed training metrics)
    eval_history.jsonl   one line per (evaluation step, seed): the raw episode metrics
    eval.json            marl-eval layout (swarm_bench.evaluation.write_eval_json)
    checkpoints/         ckpt_<update>.msgpack: the seed-vmapped TrainState as data
    learning_curve.png   mean training return over seeds with a min-max band

Everything a later process needs (``--resume``, ``swarm-bench eval``) is rebuilt from
``config.json`` by :func:`build_from_config`.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

import jax
import numpy as np

import swarm_bench
from swarm_bench.baselines.checkpoint import load_latest
from swarm_bench.baselines.config import AlgoConfig, check_algo
from swarm_bench.baselines.train import Setup, make_setup, seed_keys, vmapped_init
from swarm_bench.core.config import apply_overrides, to_dict
from swarm_bench.registry import resolve, resolved_config

RUN_FORMAT = "swarm-bench-run-v1"


def versions() -> dict[str, str]:
    """Versions of the packages that determine a run's numbers."""
    import flax
    import optax

    out = {"swarm_bench": swarm_bench.__version__, "jax": jax.__version__, "flax": flax.__version__,
           "optax": optax.__version__, "numpy": np.__version__, "python": platform.python_version()}
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return out


def device_description() -> str:
    """E.g. ``"cpu: cpu (2 devices)"`` or ``"gpu: NVIDIA H100 80GB HBM3"``."""
    devs = jax.devices()
    return f"{jax.default_backend()}: {devs[0].device_kind} ({len(devs)} device(s))"


def make_run_config(task: str, task_overrides: dict[str, Any], algo: str, cfg: AlgoConfig,
                    seeds: list[int], total_steps: int, eval_every: int, eval_episodes: int,
                    belief: bool, setup: Setup) -> dict[str, Any]:
    """The ``config.json`` object of a new run (``task_overrides`` already validated)."""
    spec = resolve(task)
    task_cfg = resolved_config(spec, task_overrides)
    return {
        "format": RUN_FORMAT,
        "task_id": spec.task_id,
        "task_config_hash": setup.env.config_hash,
        "task_overrides": {k: getattr(task_cfg, k) for k in task_overrides},
        "task_params": to_dict(task_cfg),
        "belief": bool(belief),
        "algo": algo,
        "algo_config": to_dict(cfg),
        "seeds": [int(s) for s in seeds],
        "total_steps": int(total_steps),
        "num_updates": setup.num_updates,
        "steps_per_update": setup.steps_per_update,
        "eval_every": int(eval_every),
        "eval_episodes": int(eval_episodes),
        "eval_seed": 0,
        "versions": versions(),
        "device": device_description(),
    }


def read_run_config(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Parse ``run_dir/config.json``; ``ValueError`` when missing or malformed."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != RUN_FORMAT:
        raise ValueError(f"{path} is not a {RUN_FORMAT} config")
    return cfg


def build_from_config(run_cfg: dict[str, Any]) -> tuple[Any, Setup]:
    """Rebuild the task env and the training :class:`Setup` from a ``config.json`` object.

    Checks that the rebuilt task has the recorded config hash (``ValueError`` if the
    task definition changed since the run was made).
    """
    algo = run_cfg["algo"]
    check_algo(algo)
    env = swarm_bench.make(run_cfg["task_id"], belief=bool(run_cfg["belief"]), **run_cfg["task_overrides"])
    if env.config_hash != run_cfg["task_config_hash"]:
        raise ValueError(
            f"task {run_cfg['task_id']} now has config hash {env.config_hash}, but the run was made with "
            f"{run_cfg['task_config_hash']}; the task definition changed, so this run cannot be loaded"
        )
    cfg = apply_overrides(AlgoConfig(), run_cfg["algo_config"], owner=f"{algo} (config.json)")
    return env, make_setup(env, algo, cfg, int(run_cfg["total_steps"]))


def state_template(setup: Setup, seeds: list[int]) -> Any:
    """Shapes/dtypes of the seed-vmapped TrainState (no computation: ``jax.eval_shape``)."""
    return jax.eval_shape(lambda k: vmapped_init(setup, k), seed_keys(seeds))


def seed_slice(tree: Any, i: int) -> Any:
    """The ``i``-th seed of a seed-vmapped pytree."""
    return jax.tree.map(lambda x: x[i], tree)


def load_policy(run_dir: str | os.PathLike):
    """Load the latest checkpoint of a run for evaluation.

    Returns ``(env, act_fn, params_by_seed, step)``: the task env (belief-wrapped when
    the run used ``ippo-belief``, not auto-reset), the deterministic policy
    ``act_fn(params, obs [n_agents, obs_dim], global_state, key) -> actions``,
    ``{seed: params}`` and the env steps per seed the checkpoint was trained for.
    Raises ``ValueError`` for a missing/corrupt checkpoint or a changed task config.
    """
    run_cfg = read_run_config(run_dir)
    env, setup = build_from_config(run_cfg)
    seeds = [int(s) for s in run_cfg["seeds"]]
    state, meta, _ = load_latest(Path(run_dir) / "checkpoints", state_template(setup, seeds))
    if meta.get("task_config_hash") != run_cfg["task_config_hash"]:
        raise ValueError(f"checkpoint in {run_dir} belongs to task config {meta.get('task_config_hash')}, "
                         f"not {run_cfg['task_config_hash']}")
    params = {s: seed_slice(state.params, i) for i, s in enumerate(seeds)}
    step = int(meta["update"]) * setup.steps_per_update
    return env, make_act_fn(setup), params, step


def make_act_fn(setup: Setup):
    """The deterministic evaluation policy of a run (shared by train-time and ``swarm-bench eval``)."""
    return setup.policy.act
