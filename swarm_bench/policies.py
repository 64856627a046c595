"""Scripted policies: uniform random and each task's greedy chase.

Both return an ``act_fn(params, obs, global_state, key, state=None) -> actions`` for
:func:`swarm_bench.evaluation.evaluate` (``params`` is ignored; pass ``None``). They are
the reference points of task cards and results tables
(``swarm-bench eval TASK --policy greedy``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

ActFn = Callable[..., jax.Array]


def random_policy(env: Any) -> ActFn:
    """Every agent samples uniformly from its action space with ``key``.

    Discrete tasks: int32 ``[n_agents]`` uniform in ``[0, n)``. Continuous tasks:
    float32 ``[n_agents, *shape]`` uniform in ``[low, high]`` of the Box (which must be
    bounded).
    """
    space = env.action_space
    n_agents = env.num_agents
    if hasattr(space, "n"):
        n = int(space.n)

        def act(params, obs, global_state, key, state=None):
            """Uniform discrete actions ``[n_agents]`` int32."""
            return jax.random.randint(key, (n_agents,), 0, n, dtype=jnp.int32)

        return act
    low = np.asarray(space.low, np.float32)
    high = np.asarray(space.high, np.float32)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(
            f"{env.task_id}: the random policy needs a bounded action Box, got {space}"
        )
    shape = (n_agents, *tuple(space.shape))

    def act(params, obs, global_state, key, state=None):
        """Uniform continuous actions ``[n_agents, *shape]`` float32 in ``[low, high]``."""
        return jax.random.uniform(key, shape, jnp.float32, jnp.asarray(low), jnp.asarray(high))

    return act


def greedy_policy(env: Any) -> ActFn:
    """The task's scripted greedy chase ``env.greedy_actions(state, key)``.

    Every agent heads for the nearest target it sees (using only its own observation,
    read from the state for convenience) and wanders randomly otherwise. Needs the env
    state, so :func:`~swarm_bench.evaluation.evaluate` passes ``state=``.
    """
    if not callable(getattr(env, "greedy_actions", None)):
        raise ValueError(f"{getattr(env, 'task_id', env)} has no greedy_actions(state, key) policy")

    def act(params, obs, global_state, key, state=None):
        """Greedy actions ``[n_agents, ...]`` from the env state."""
        if state is None:
            raise ValueError("the greedy policy needs the env state: call act_fn(..., state=state)")
        return env.greedy_actions(state, key)

    return act


POLICIES: dict[str, Callable[[Any], ActFn]] = {"random": random_policy, "greedy": greedy_policy}


def make_policy(name: str, env: Any) -> ActFn:
    """Scripted policy ``name`` (``"random"`` or ``"greedy"``) for ``env``."""
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose one of {', '.join(sorted(POLICIES))}")
    return POLICIES[name](env)
