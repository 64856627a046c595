"""PPO-family baselines in JAX: ``ppo``, ``ippo``, ``ippo-belief`` and ``mappo``.

One training loop (:mod:`.train`) serves all four; they differ only in what the actor
and critic read (:mod:`.policy`). Defaults per algorithm live in ``configs/*.toml``.

    swarm-bench train catmouse-grid --algo ippo --seeds 4 --steps 300000

:func:`load_policy` reopens a run directory for evaluation (``swarm-bench eval``).
Submodules are imported lazily so ``import swarm_bench.baselines`` stays cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["load_policy", "ALGORITHMS"]

ALGORITHMS = ("ppo", "ippo", "ippo-belief", "mappo")


def load_policy(run_dir: Any):
    """``(env, act_fn, params_by_seed, step)`` of a run directory; see :func:`.run.load_policy`."""
    from swarm_bench.baselines.run import load_policy as _load

    return _load(run_dir)
