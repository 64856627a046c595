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
    """Act in every env with the stochastic policy, step, and record the transition (values included)."""
    carry2, (tr, final_obs, final_gs) = _act_step(env, policy, params, carry)
    value = jax.vmap(policy.value, in_axes=(None, 0, 0))
    return carry2, tr.replace(value=value(params, carry.obs, carry.gs),
                              final_value=value(params, final_obs, final_gs))


def rollout(env, policy: ActorCritic, params: dict, carry: EnvCarry,
            num_steps: int) -> tuple[EnvCarry, Transition]:
    """``num_steps`` env steps in a ``lax.scan``; returns the carry and ``[T, E, ...]`` transitions."""
    def body(c: EnvCarry, _: None) -> tuple[EnvCarry, Transition]:
        return env_step(env, policy, params, c)

    return jax.lax.scan(body, carry, None, length=num_steps)


def values_of(policy: ActorCritic, params: dict, obs: jax.Array, gs: jax.Array) -> jax.Array:
    """Critic values ``[..., K]`` of observations ``[..., A, obs_dim]`` and global states ``[..., G]``.

    Any number of leading axes (time, envs) are flattened into one batch, so the critic
    runs as one large matrix product instead of one small product per step.
    """
    lead = obs.shape[:-2]
    flat_obs = obs.reshape((-1,) + obs.shape[-2:])
    flat_gs = gs.reshape((-1,) + gs.shape[len(lead):])
    v = jax.vmap(policy.value, in_axes=(None, 0, 0))(params, flat_obs, flat_gs)
    return v.reshape(lead + v.shape[1:])


def _act_step(env, policy: ActorCritic, params: dict,
              carry: EnvCarry) -> tuple[EnvCarry, tuple[Transition, jax.Array, jax.Array]]:
    """Act and step once, without the critic (values zero): ``(carry, (transition, final_obs, final_gs))``.

    ``final_obs`` / ``final_gs`` are the observation and global state an episode ended on
    (the bootstrap of truncated steps); :func:`env_step` and :func:`rollout_deferred` fill
    in the values from them.
    """
    key, k_act = jax.random.split(carry.key)
    keys = jax.random.split(k_act, carry.obs.shape[0])
    raw, logp = jax.vmap(policy.sample, in_axes=(None, 0, 0, 0))(params, carry.obs, carry.gs, keys)
    env_state, ts = env.step(carry.env_state, jax.vmap(policy.to_env)(raw))
    done = jnp.logical_or(ts.terminated, ts.truncated)
    reward = jax.vmap(policy.stream_reward)(ts.reward)
    tr = Transition(
        obs=carry.obs, gs=carry.gs, action=raw, log_prob=logp, value=jnp.zeros_like(reward),
        reward=reward, terminated=ts.terminated, truncated=ts.truncated,
        final_value=jnp.zeros_like(reward),
        episode_return=jnp.where(done, jnp.sum(ts.info["episode_return"], axis=-1), 0.0),
        episode_length=jnp.where(done, ts.info["episode_length"], 0).astype(jnp.int32),
        reward_terms={k: jnp.sum(v, axis=-1) for k, v in ts.info.items() if k.startswith(REWARD_TERM_PREFIX)},
    )
    gs = env.global_state(env_state)
    return EnvCarry(env_state, ts.obs, gs, key), (tr, ts.info["final_obs"], ts.info["final_global_state"])


def rollout_deferred(env, policy: ActorCritic, params: dict, carry: EnvCarry,
                     num_steps: int) -> tuple[EnvCarry, Transition]:
    """Same result as :func:`rollout`, with the critic run once over the whole rollout after the scan."""
    def body(c: EnvCarry, _: None):
        return _act_step(env, policy, params, c)

    carry, (traj, final_obs, final_gs) = jax.lax.scan(body, carry, None, length=num_steps)
    traj = traj.replace(value=values_of(policy, params, traj.obs, traj.gs),
                        final_value=values_of(policy, params, final_obs, final_gs))
    return carry, traj
