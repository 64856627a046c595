"""PPO-family baselines in JAX: ``ppo``, ``ppo-joint``, ``ippo``, ``ippo-belief`` and ``mappo``.

One training loop (:mod:`.train`) serves all five; they differ only in what the actor
and critic read (:mod:`.policy`). Defaults per algorithm live in ``configs/*.toml``.

    swarm-bench train catmouse-grid --algo ippo --seeds 4 --steps 300000

:func:`load_policy` reopens a run directory as a callable policy (:mod:`.inference`)::

    policy = swarm_bench.baselines.load_policy("runs/my-run")
    actions = policy(ts.obs, key)      # [n_agents, obs_dim] -> [n_agents, ...]

Submodules are imported lazily so ``import swarm_bench.baselines`` stays cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_policy", "ALGORITHMS"]

ALGORITHMS = ("ppo", "ppo-joint", "ippo", "ippo-belief", "mappo")


def load_policy(run_dir: Any, seed: int | None = None):
    """The trained :class:`~.inference.Policy` of ``run_dir`` for ``seed`` (default: first).

    ``policy(obs [n_agents, obs_dim], key) -> actions [n_agents, ...]``; ``policy.env`` is
    the run's task. It also unpacks as ``env, act_fn, params_by_seed, step``. See
    :mod:`.inference` for the shapes.
    """
    from swarm_bench.baselines.inference import load_policy as _load

    return _load(run_dir, seed)
