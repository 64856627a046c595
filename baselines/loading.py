"""Loading a run directory: the env and training setup rebuilt from ``config.json``, and the
trained parameters of its newest checkpoint (checked to belong to the run)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import jax

import swarm_bench
from swarm_bench.baselines.checkpoint import check_checkpoint, load_latest
from swarm_bench.baselines.config import AlgoConfig, check_algo
from swarm_bench.baselines.run_dir import read_run_config
from swarm_bench.baselines.train import Setup, make_setup, seed_keys, vmapped_init
from swarm_bench.core.config import apply_overrides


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


def make_act_fn(setup: Setup):
    """The deterministic evaluation policy of a run (shared by train-time and ``swarm-bench eval``)."""
    return setup.policy.act


def load_run(run_dir: str | os.PathLike,
             run_cfg: dict[str, Any] | None = None) -> tuple[Any, Setup, dict[int, Any], int]:
    """``(env, setup, params_by_seed, step)`` of a run's latest checkpoint.

    ``env`` is the task env (belief-wrapped when the run used ``ippo-belief``, not
    auto-reset), ``setup`` the training :class:`Setup` (its ``policy`` is the
    actor-critic), ``{seed: params}`` and the env steps per seed the checkpoint was
    trained for. ``run_cfg``: the run's ``config.json`` when the caller already read it.
    Raises ``ValueError`` for a missing/corrupt checkpoint, one of another run
    (:func:`.checkpoint.check_checkpoint`) or a changed task config.
    """
    run_cfg = read_run_config(run_dir) if run_cfg is None else run_cfg
    env, setup = build_from_config(run_cfg)
    params, step = latest_params(run_dir, run_cfg, setup)
    return env, setup, params, step


def latest_params(run_dir: str | os.PathLike, run_cfg: dict[str, Any],
                  setup: Setup) -> tuple[dict[int, Any], int]:
    """``({seed: params}, step)`` of the latest checkpoint of the run built as ``setup``
    (:func:`load_run`'s checks); ``step`` is env steps per seed."""
    seeds = [int(s) for s in run_cfg["seeds"]]
    try:
        state, meta, path = load_latest(Path(run_dir) / "checkpoints", state_template(setup, seeds))
    except ValueError as exc:
        if "saved none yet" in str(exc):
            raise ValueError(f"{exc}; 'swarm-bench train --resume {run_dir}' continues it") from None
        raise
    check_checkpoint(meta, run_cfg, path)
    params = {s: seed_slice(state.params, i) for i, s in enumerate(seeds)}
    return params, int(meta["update"]) * setup.steps_per_update


def load_policy(run_dir: str | os.PathLike):
    """Load the latest checkpoint of a run for evaluation.

    Returns ``(env, act_fn, params_by_seed, step)``: as :func:`load_run`, with the
    deterministic policy ``act_fn(params, obs [n_agents, obs_dim], global_state, key) ->
    actions`` in place of the setup. The public form is
    :func:`swarm_bench.baselines.load_policy` (a callable :class:`~.inference.Policy`).
    """
    env, setup, params, step = load_run(run_dir)
    return env, make_act_fn(setup), params, step
