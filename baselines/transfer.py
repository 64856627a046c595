"""A run's trained policy on its task at other settings (another swarm size): the checks that
it can act there unchanged, and loading it so (``swarm-bench eval RUN --override``)."""

from __future__ import annotations

import os
from typing import Any

import jax
import numpy as np

import swarm_bench
from swarm_bench.baselines.loading import build_from_config, latest_params
from swarm_bench.baselines.run_dir import read_run_config
from swarm_bench.baselines.train import Setup
from swarm_bench.registry import resolve, resolved_config


def typed_overrides(run_cfg: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` of the task of a run (its ``config.json`` object ``run_cfg``) as the typed
    values they resolve to (``{"n_cats": "256"}`` -> ``{"n_cats": 256}``); the task's
    ``ValueError`` for an unknown key or a bad value (nothing is built or loaded)."""
    spec = resolve(run_cfg["task_id"])
    cfg = resolved_config(spec, {**run_cfg["task_overrides"], **overrides})
    return {k: getattr(cfg, k) for k in overrides}


def load_policy_at(run_dir: str | os.PathLike, overrides: dict[str, Any],
                   run_cfg: dict[str, Any] | None = None):
    """A run's trained policy, unchanged, on its task with other settings (e.g. another swarm size).

    ``overrides`` (task parameters, e.g. ``{"n_cats": 256, "n_mice": 128}``) are applied over
    the run's own task overrides; unknown keys and bad values get ``swarm_bench.make``'s
    error. ``run_cfg``: the run's ``config.json`` when the caller already read it. Returns
    ``(env, act_fn, params_by_seed, step)`` like :func:`.loading.load_policy`, with
    ``env`` the task at the new settings and ``act_fn`` the run's actor built for it, the
    parameters untouched. ``ValueError`` (one line, naming the fix) when the policy cannot
    run there: a change of agent or target counts with an observation that depends on them
    (``obs_size_invariant`` false, e.g. the dense observation), a one-hot agent id or one
    network per agent, or a changed observation, global-state (centralised actors) or
    action shape.
    """
    from swarm_bench.baselines.policy import make_actor_critic

    if not overrides:
        raise ValueError("--override needs at least one task setting, e.g. --override n_cats=256 n_mice=128")
    run_cfg = read_run_config(run_dir) if run_cfg is None else run_cfg
    task_id = run_cfg["task_id"]
    # Built first: an unknown key or a bad value fails before any checkpoint is read.
    target = swarm_bench.make(task_id, belief=bool(run_cfg["belief"]), **{**run_cfg["task_overrides"],
                                                                           **overrides})
    env, setup = build_from_config(run_cfg)
    check_transfer(run_dir, task_id, env, target, setup)  # before reading any weights
    params, step = latest_params(run_dir, run_cfg, setup)
    policy = make_actor_critic(target, run_cfg["algo"], setup.cfg)
    want = jax.eval_shape(policy.init, jax.random.key(0))["actor"]
    have = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype), params[min(params)]["actor"])
    if jax.tree.structure(want) != jax.tree.structure(have) or jax.tree.leaves(want) != jax.tree.leaves(have):
        raise ValueError(f"{run_dir}: the override changes the shapes of the run's actor network "
                         f"(algo {run_cfg['algo']}); only settings that keep the policy's inputs and "
                         "outputs can be evaluated")
    return target, policy.act, params, step


def check_transfer(run_dir, task_id: str, env, target, setup: Setup) -> None:
    """``ValueError`` naming the problem and the fix when ``setup``'s policy, trained on
    ``env``, cannot act unchanged on ``target`` (see :func:`load_policy_at`)."""
    import dataclasses

    pol = setup.policy
    inner = getattr(env, "unwrapped", env)
    cfg, new_cfg = inner.cfg, getattr(target, "unwrapped", target).cfg
    # Counts of agents and targets are the config's n_* fields (n_cats, n_mice, n_trees, ...).
    resized = [f"{f.name} {getattr(cfg, f.name)} -> {getattr(new_cfg, f.name)}"
               for f in dataclasses.fields(cfg)
               if f.name.startswith("n_") and getattr(cfg, f.name) != getattr(new_cfg, f.name)]
    if target.num_agents != env.num_agents and not resized:
        resized = [f"agents {env.num_agents} -> {target.num_agents}"]
    if resized and not getattr(inner, "obs_size_invariant", False):
        obs = getattr(cfg, "obs", None)
        what = f"obs={obs}" if obs else "its observation"
        ident = " agent_id=false" if pol.use_id else ""
        raise ValueError(f"{run_dir}: {task_id}'s observation ({what}, {pol.obs_dim} floats) depends on the "
                         f"number of agents and targets, so the policy cannot run at {', '.join(resized)}; "
                         f"train with a size-invariant observation (obs=local{ident}: catmouse-continuous "
                         "v0/v1, catmouse-swarm) to evaluate at other sizes")
    if resized and pol.use_id and target.num_agents != env.num_agents:
        raise ValueError(f"{run_dir}: the policy reads a one-hot agent id of {env.num_agents} entries "
                         f"(agent_id=true), so it cannot run at {', '.join(resized)}; train with "
                         "agent_id=false to evaluate at other sizes")
    if pol.independent and target.num_agents != env.num_agents:
        raise ValueError(f"{run_dir}: every agent has its own network (shared_params=false), so the policy "
                         f"cannot run at {', '.join(resized)}; train with shared_params=true agent_id=false")
    if pol.actor_scope == "global" and target.global_state_size != env.global_state_size:
        raise ValueError(f"{run_dir}: the {pol.algo} actor reads the global state ({env.global_state_size} "
                         f"floats here, {target.global_state_size} with the override); use a decentralised "
                         "actor (--algo ippo or mappo) with obs=local to evaluate at other sizes")
    if tuple(target.observation_space.shape) != tuple(env.observation_space.shape):
        raise ValueError(f"{run_dir}: the override changes the observation from {pol.obs_dim} to "
                         f"{int(np.prod(target.observation_space.shape))} floats per agent; the policy's "
                         "input is fixed: keep k_neighbours (and what else sets obs_dim) as trained")
    if target.action_space != env.action_space:
        raise ValueError(f"{run_dir}: the override changes the action space from {env.action_space} to "
                         f"{target.action_space}; keep action_mode as trained")
