"""What fits in device memory: an estimate made before anything is allocated, and the largest
training batch, found by halving ``num_envs`` after a run died of ``RESOURCE_EXHAUSTED``.

:func:`check_run_fits` refuses a run whose parameters, rollout buffer and minibatch work
cannot fit the device (``hidden_size=65536 hidden_layers=16``, ``num_envs=1048576
num_steps=100000``) in one line, before compiling and before its run directory exists.
The estimate counts only arrays the run must hold, so it is a lower bound: a run it lets
through may still run out of memory (then :func:`out_of_memory_line` names a setting that
fits), but a run it refuses could never have fitted.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from swarm_bench.core.device_memory import device_memory_bytes, format_bytes, is_out_of_memory

#: Bytes per number: every training array is float32 or int32.
_WORD = 4


def estimate_run_bytes(setup: Any, num_seeds: int) -> dict[str, int]:
    """Lower-bound bytes of a training run's device arrays, by part (no allocation, no compile).

    ``setup`` is the run's :class:`~.train.Setup`. Returns ``{"parameters", "rollout",
    "batch", "total"}``: ``parameters`` counts the parameters three times per seed (weights and
    Adam's two moments, from ``jax.eval_shape`` of the initialiser), ``rollout`` the
    ``num_steps x num_envs`` transitions (observations, global state, actions, log-probs,
    values, rewards, flags), ``batch`` the flattened batch, its shuffled copy and the
    advantages (twice the rollout) plus one minibatch's hidden activations for actor and
    critic, forward and backward. ``total`` is their sum over ``num_seeds`` seeds.
    """
    import math

    import jax

    cfg, pol = setup.cfg, setup.policy
    shapes = jax.eval_shape(pol.init, jax.random.key(0))
    n_params = sum(math.prod(x.shape) for x in jax.tree.leaves(shapes))
    agents, streams = pol.num_agents, pol.n_streams
    act = 1 if pol.discrete else pol.act_dim
    # One env's transition: obs, global state, action, log-prob/value/reward/final value per
    # stream, and the episode's return and length (the one-byte flags are left out: a lower bound).
    per_env_step = agents * pol.obs_dim + pol.global_state_size + agents * act + 4 * streams + 2
    rollout = cfg.num_steps * cfg.num_envs * per_env_step * _WORD
    minibatch_rows = cfg.num_steps * cfg.num_envs // max(cfg.num_minibatches, 1) * agents
    activations = minibatch_rows * cfg.hidden_size * cfg.hidden_layers * 2 * 2 * _WORD  # 2 nets, fwd+bwd
    parts = {"parameters": 3 * n_params * _WORD, "rollout": rollout, "batch": 2 * rollout + activations}
    return {**{k: v * num_seeds for k, v in parts.items()}, "total": sum(parts.values()) * num_seeds}


def check_run_fits(setup: Any, num_seeds: int) -> None:
    """``ValueError`` (one line: what the run needs, part by part, what the device holds, and
    the keys that shrink it) when :func:`estimate_run_bytes` exceeds the device's memory.

    A run spread over several accelerators (``setup.placement``) has their memory together;
    CPU devices share the host's memory."""
    import jax

    need = estimate_run_bytes(setup, num_seeds)
    have, what = device_memory_bytes()
    if have is None:
        return
    devices = getattr(setup.placement, "num_devices", 1) or 1
    if jax.default_backend() != "cpu":
        have, what = have * devices, (what if devices == 1 else f"{devices} x {what}")
    if need["total"] <= have:
        return
    cfg = setup.cfg
    raise ValueError(
        f"this run needs at least {format_bytes(need['total'])} of memory but the {what} holds "
        f"{format_bytes(have)}: parameters and optimiser state {format_bytes(need['parameters'])} "
        f"(hidden_size={cfg.hidden_size} hidden_layers={cfg.hidden_layers}), rollout buffer "
        f"{format_bytes(need['rollout'])} (num_envs={cfg.num_envs} x num_steps={cfg.num_steps}), batch "
        f"{format_bytes(need['batch'])}, for {num_seeds} seed(s); make these smaller (or train fewer "
        "--seeds at once)")


def out_of_memory_line(run_dir: Any, run_cfg: dict[str, Any] | None = None) -> str:
    """The one-line error of a training run that ran out of device memory, with a setting that fits.

    ``run_cfg``: the run's ``config.json`` content (read from ``run_dir`` when None). A run
    that failed before training has already removed its directory, so the hint then says only
    to train again.
    """
    from pathlib import Path

    from swarm_bench.baselines.run_dir import read_run_config

    if run_cfg is None:
        run_cfg = read_run_config(run_dir)
    n, seeds = run_cfg["algo_config"]["num_envs"], len(run_cfg["seeds"])
    fit = largest_fitting_num_envs(run_cfg)
    again = (f"delete {run_dir} and train again" if Path(run_dir).exists() and any(Path(run_dir).iterdir())
             else "train again")
    hint = (f"the largest that fit was num_envs={fit}: {again} with num_envs={fit}"
            if fit else "not even num_envs=1 fit: train fewer --seeds at once or use a larger device")
    return f"out of device memory (RESOURCE_EXHAUSTED) with num_envs={n} x {seeds} seed(s); {hint}"


def largest_fitting_num_envs(run_cfg: dict[str, Any], max_tries: int = 20) -> int | None:
    """Largest of ``num_envs // 2, // 4, ...`` whose first update runs, for a run's ``config.json``.

    Each candidate builds the run's setup with that ``num_envs`` (same seeds, algorithm
    and task), initialises it and runs one update. Candidates that break the config's
    rules (``num_envs * num_steps`` divisible by ``num_minibatches``) are skipped.
    Returns None when even 1 env per seed runs out of memory; other errors propagate.
    """
    import jax

    from swarm_bench.baselines import train
    from swarm_bench.baselines.loading import build_from_config

    env, setup = build_from_config(run_cfg)
    keys = train.seed_keys([int(s) for s in run_cfg["seeds"]])
    n = setup.cfg.num_envs // 2
    for _ in range(max_tries):
        if n < 1:
            return None
        cfg = dataclasses.replace(setup.cfg, num_envs=n)
        try:
            cfg.check()
        except ValueError:
            n //= 2
            continue
        probe = train.make_setup(env, run_cfg["algo"], cfg, int(run_cfg["total_steps"]))
        try:
            jax.block_until_ready(train.vmapped_chunk(probe, train.vmapped_init(probe, keys), 1))
            return n
        except Exception as exc:
            if not is_out_of_memory(exc):
                raise
        n //= 2
    return None
