"""Composable training wrappers: auto-reset and batching.

Typical use in a trainer::

    env = Batched(AutoReset(swarm_bench.make("catmouse-grid")), num_envs=1024)
    state, ts = env.reset(key)                  # ts.obs: [1024, n_agents, obs_dim]
    state, ts = env.step(state, actions)        # actions: [1024, n_agents, ...]

``AutoReset`` starts a new episode inside ``step`` when the last one ended, and keeps
what the finished episode looked like in ``ts.info``:

- ``final_obs`` ``[n_agents, obs_dim]``: the observation the episode ended on (equal
  to ``ts.obs`` on steps that did not end an episode), so a truncated episode can be
  bootstrapped from ``V(final_obs)`` rather than from the next episode's first state;
- ``final_global_state`` ``[global_state_size]``: the same for centralised critics;
- ``episode_return`` ``[n_agents]``, ``episode_length`` (int32): undiscounted return of
  each agent and length of the episode that just ended (valid where ``ts.done``).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from swarm_bench.core.types import Env, Timestep


@struct.dataclass
class AutoResetState:
    """State of :class:`AutoReset`: the inner state plus running episode statistics."""

    inner: Any
    episode_return: jax.Array  # [n_agents] float32, current episode so far
    episode_length: jax.Array  # int32 scalar
    #: Returns of the last finished episode (for logging between ends).
    last_return: jax.Array
    last_length: jax.Array


class _Delegate(Env):
    """Forward the static attributes of the wrapped env."""

    def __init__(self, env: Env):
        self.env = env
        self.num_agents = env.num_agents
        self.observation_space = env.observation_space
        self.action_space = env.action_space
        self.global_state_size = env.global_state_size
        self.task_id = env.task_id
        self.config_hash = env.config_hash

    def __getattr__(self, name: str) -> Any:
        # Only reached for attributes not found normally (e.g. ``cfg``).
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)

    @property
    def unwrapped(self) -> Env:
        """The innermost task environment."""
        env = self.env
        while isinstance(env, _Delegate):
            env = env.env
        return env


class AutoReset(_Delegate):
    """Reset inside ``step`` when an episode ends (see the module docstring)."""

    def reset(self, key: jax.Array) -> tuple[AutoResetState, Timestep]:
        """Reset the inner env; episode statistics start at zero."""
        inner, ts = self.env.reset(key)
        zeros = jnp.zeros((self.num_agents,), jnp.float32)
        state = AutoResetState(inner, zeros, jnp.int32(0), zeros, jnp.int32(0))
        return state, self._with_final(ts, ts.obs, self.env.global_state(inner), state)

    def step(self, state: AutoResetState, actions: jax.Array) -> tuple[AutoResetState, Timestep]:
        """Step; when the episode ends, reset with the key carried in the inner state."""
        inner, ts = self.env.step(state.inner, actions)
        ep_ret = state.episode_return + ts.reward
        ep_len = state.episode_length + 1
        done = ts.done
        final_gs = self.env.global_state(inner)
        # The reset key is the inner state's fresh key: a finished episode never uses
        # it again, so the new episode gets unused randomness and the whole run stays a
        # pure function of the initial key.
        new_inner, new_ts = self.env.reset(inner.key)
        pick = lambda a, b: jax.tree.map(lambda x, y: jnp.where(done, x, y), a, b)
        next_inner = pick(new_inner, inner)
        out_obs = jnp.where(done, new_ts.obs, ts.obs)
        # Locality info describes the observation the agent will act on next.
        info = dict(ts.info)
        info["comm"] = jnp.where(done, new_ts.info["comm"], ts.info["comm"])
        info["components"] = jnp.where(done, new_ts.info["components"], ts.info["components"])
        new_state = AutoResetState(
            inner=next_inner,
            episode_return=jnp.where(done, 0.0, ep_ret),
            episode_length=jnp.where(done, 0, ep_len).astype(jnp.int32),
            last_return=jnp.where(done, ep_ret, state.last_return),
            last_length=jnp.where(done, ep_len, state.last_length).astype(jnp.int32),
        )
        out = ts.replace(obs=out_obs, info=info)
        out = self._with_final(out, ts.obs, final_gs, new_state)
        out.info["episode_return"] = ep_ret
        out.info["episode_length"] = ep_len.astype(jnp.int32)
        return new_state, out

    def global_state(self, state: AutoResetState) -> jax.Array:
        """Global state of the episode now running (after any reset)."""
        return self.env.global_state(state.inner)

    def locality_view(self, state: AutoResetState):
        """The inner task's :class:`~swarm_bench.core.types.LocalityView` of the running episode."""
        return self.env.locality_view(state.inner)

    def greedy_actions(self, state: AutoResetState, key: jax.Array) -> jax.Array:
        """The inner task's scripted greedy actions for the running episode."""
        return self.env.greedy_actions(state.inner, key)

    @staticmethod
    def _with_final(ts: Timestep, final_obs, final_gs, state: AutoResetState) -> Timestep:
        info = dict(ts.info)
        info["final_obs"] = final_obs
        info["final_global_state"] = final_gs
        info.setdefault("episode_return", state.episode_return)
        info.setdefault("episode_length", state.episode_length)
        return ts.replace(info=info)


class Batched(_Delegate):
    """``num_envs`` independent copies of ``env`` stepped together with ``jax.vmap``.

    All arrays gain a leading env axis ``[num_envs, ...]``. ``reset(key)`` splits one
    key into ``num_envs`` keys (deterministic in ``key``).
    """

    def __init__(self, env: Env, num_envs: int):
        super().__init__(env)
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = int(num_envs)
        self._reset = jax.vmap(env.reset)
        self._step = jax.vmap(env.step)
        self._global = jax.vmap(env.global_state)

    def reset(self, key: jax.Array):
        """Reset all envs from one key; returns batched ``(state, timestep)``."""
        return self._reset(jax.random.split(key, self.num_envs))

    def step(self, state, actions: jax.Array):
        """Step all envs with ``actions`` ``[num_envs, n_agents, ...]``."""
        want = (self.num_envs, *self.env.action_shape)
        if tuple(jnp.shape(actions)) != want:
            raise ValueError(
                f"{self.task_id}: batched actions have shape {tuple(jnp.shape(actions))}, "
                f"expected {want} (num_envs, n_agents, *action_shape)"
            )
        return self._step(state, actions)

    def global_state(self, state) -> jax.Array:
        """``[num_envs, global_state_size]``."""
        return self._global(state)
