"""Generalised advantage estimation with correct termination and truncation handling.

For a rollout of ``T`` steps (time axis first; any trailing batch/agent axes)::

    next_value_t = 0                      if terminated_t   (the episode really ended)
                 = final_value_t          if truncated_t    (time limit: V(final_obs_t))
                 = value_{t+1}            otherwise         (value_T := last_value)
    delta_t      = reward_t + gamma * next_value_t - value_t
    A_t          = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}

so a truncated episode is bootstrapped from the value of the observation it ended on
(``ts.info["final_obs"]`` of :class:`swarm_bench.core.wrappers.AutoReset`), not from the
next episode's first state, and the trace is cut at every episode end so nothing leaks
across episodes. Computed once per rollout in one reverse ``lax.scan``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _expand(flag: jax.Array, like: jax.Array) -> jax.Array:
    """Broadcast a ``[T, *batch]`` flag against ``[T, *batch, *extra]`` values."""
    return flag.reshape(flag.shape + (1,) * (like.ndim - flag.ndim))


def gae(reward: jax.Array, value: jax.Array, last_value: jax.Array, terminated: jax.Array,
        truncated: jax.Array, final_value: jax.Array, gamma: float,
        lam: float) -> tuple[jax.Array, jax.Array]:
    """Advantages and value targets of one rollout.

    Args:
        reward: ``[T, *S]`` rewards of each transition.
        value: ``[T, *S]`` critic values of the observation each step acted on.
        last_value: ``[*S]`` value of the observation after the last step.
        terminated: ``[T, *B]`` bool, step ``t`` ended its episode by the task rules
            (``B`` is a prefix of ``S``; flags broadcast over the remaining axes).
        truncated: ``[T, *B]`` bool, step ``t`` hit the time limit (not terminated).
        final_value: ``[T, *S]`` value of the observation step ``t`` ended on
            (only read where ``truncated``).
        gamma: discount factor.
        lam: GAE lambda.

    Returns:
        ``(advantages, returns)``, both ``[T, *S]``; ``returns = advantages + value``.
    """
    term = _expand(terminated, value).astype(value.dtype)
    trunc = _expand(truncated, value).astype(value.dtype) * (1.0 - term)
    done = jnp.maximum(term, trunc)
    next_value = jnp.concatenate([value[1:], last_value[None]], axis=0)
    bootstrap = (1.0 - done) * next_value + trunc * final_value
    delta = reward + gamma * bootstrap - value
    cont = gamma * lam * (1.0 - done)

    def backward(carry: jax.Array, xs: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        d, c = xs
        adv = d + c * carry
        return adv, adv

    _, adv = jax.lax.scan(backward, jnp.zeros_like(last_value), (delta, cont), reverse=True)
    return adv, adv + value
