"""What fits in device memory: the largest training batch, found by halving ``num_envs``.

Used after a run died of ``RESOURCE_EXHAUSTED``, so the error can name a setting that
works instead of only saying that this one did not.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from swarm_bench.core.device_memory import is_out_of_memory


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
