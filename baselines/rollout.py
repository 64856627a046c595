"""Collect one rollout of ``num_steps`` transitions from ``num_envs`` envs in a ``lax.scan``.

The env is ``Batched(AutoReset(task))``: episodes restart inside ``step`` and
``ts.info["final_obs"]`` / ``["final_global_state"]`` keep the observation an episode
ended on, from which truncated episodes are bootstrapped (see :mod:`.gae`).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from swarm_bench.baselines.policy import ActorCritic
from swarm_bench.core.types import REWARD_TERM_PREFIX


@struct.dataclass
class Transition:
    """One step of ``E`` envs (the rollout stacks these along a leading time axis).

    ``K`` is the number of value streams (``ActorCritic.n_streams``).
    """

    obs: jax.Array            # [E, A, obs_dim] observation acted on
    gs: jax.Array             # [E, G] global state acted on
    action: jax.Array         # [E, A] int32 or [E, A, d] raw (unclipped) actions
    log_prob: jax.Array       # [E, K] behaviour log-probabilities
    value: jax.Array          # [E, K] V(obs)
    reward: jax.Array         # [E, K]
    terminated: jax.Array     # [E] bool
    truncated: jax.Array      # [E] bool
    final_value: jax.Array    # [E, K] V(final_obs): the bootstrap at truncated steps
    episode_return: jax.Array  # [E] team return (sum over agents) of an episode ending here
    episode_length: jax.Array  # [E] int32 length of an episode ending here
    #: ``{"reward/<term>": [E]}``: each reward term of the task summed over agents (logging only).
    reward_terms: dict[str, jax.Array]


@struct.dataclass
class EnvCarry:
    """What the rollout scan threads through time."""

    env_state: Any
    obs: jax.Array  # [E, A, obs_dim]
    gs: jax.Array   # [E, G]
    key: jax.Array


def env_step(env, policy: ActorCritic, params: dict, carry: EnvCarry) -> tuple[EnvCarry, Transition]:
    """Act in every env with the stochastic policy, step, and record the transition."""
    key, k_act = jax.random.split(carry.key)
    keys = jax.random.split(k_act, carry.obs.shape[0])
    raw, logp = jax.vmap(policy.sample, in_axes=(None, 0, 0, 0))(params, carry.obs, carry.gs, keys)
    value = jax.vmap(policy.value, in_axes=(None, 0, 0))(params, carry.obs, carry.gs)
    env_state, ts = env.step(carry.env_state, jax.vmap(policy.to_env)(raw))
    final_value = jax.vmap(policy.value, in_axes=(None, 0, 0))(
        params, ts.info["final_obs"], ts.info["final_global_state"])
    done = jnp.logical_or(ts.terminated, ts.truncated)
    tr = Transition(
        obs=carry.obs, gs=carry.gs, action=raw, log_prob=logp, value=value,
        reward=jax.vmap(policy.stream_reward)(ts.reward),
        terminated=ts.terminated, truncated=ts.truncated, final_value=final_value,
        episode_return=jnp.where(done, jnp.sum(ts.info["episode_return"], axis=-1), 0.0),
        episode_length=jnp.where(done, ts.info["episode_length"], 0).astype(jnp.int32),
        reward_terms={k: jnp.sum(v, axis=-1) for k, v in ts.info.items() if k.startswith(REWARD_TERM_PREFIX)},
    )
    gs = env.global_state(env_state)
    return EnvCarry(env_state, ts.obs, gs, key), tr


def rollout(env, policy: ActorCritic, params: dict, carry: EnvCarry,
            num_steps: int) -> tuple[EnvCarry, Transition]:
    """``num_steps`` env steps in a ``lax.scan``; returns the carry and ``[T, E, ...]`` transitions."""
    def body(c: EnvCarry, _: None) -> tuple[EnvCarry, Transition]:
        return env_step(env, policy, params, c)

    return jax.lax.scan(body, carry, None, length=num_steps)
