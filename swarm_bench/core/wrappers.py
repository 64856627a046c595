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

import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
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


class Wrapper(Env):
    """Base of every wrapper: forwards the static attributes of the wrapped env.

    Attributes not set by a subclass (e.g. ``cfg``) are looked up on the wrapped env;
    ``unwrapped`` is the innermost task.
    """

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
        while isinstance(env, Wrapper):
            env = env.env
        return env


class InnerStateWrapper(Wrapper):
    """A wrapper whose state keeps the wrapped env's state in ``state.inner``.

    The task-level views (global state, locality view, scripted greedy actions) are the
    wrapped env's, read from ``state.inner``: :class:`AutoReset` and
    :class:`~swarm_bench.belief.wrapper.BeliefEnv` share them from here.
    """

    def global_state(self, state: Any) -> jax.Array:
        """``[global_state_size]`` global state of the wrapped env's state ``state.inner``."""
        return self.env.global_state(state.inner)

    def locality_view(self, state: Any):
        """The wrapped env's :class:`~swarm_bench.core.types.LocalityView` of ``state.inner``."""
        return self.env.locality_view(state.inner)

    def greedy_actions(self, state: Any, key: jax.Array) -> jax.Array:
        """The wrapped env's scripted greedy actions for ``state.inner``."""
        return self.env.greedy_actions(state.inner, key)


class AutoReset(InnerStateWrapper):
    """Reset inside ``step`` when an episode ends (see the module docstring)."""

    def reset(self, key: jax.Array) -> tuple[AutoResetState, Timestep]:
        """Reset the inner env; episode statistics start at zero."""
        inner, ts = self.env.reset(key)
        zeros = jnp.zeros((self.num_agents,), jnp.float32)
        state = AutoResetState(inner, zeros, jnp.int32(0), zeros, jnp.int32(0))
        return state, self._with_final(ts, ts.obs, self.env.global_state(inner), state)

    def step(self, state: AutoResetState, actions: jax.Array) -> tuple[AutoResetState, Timestep]:
        """Step; when the episode ends, reset with the key carried in the inner state."""
        inner, ts, ep_ret, ep_len = self.advance(state, actions)
        # The reset key is the inner state's fresh key: a finished episode never uses
        # it again, so the new episode gets unused randomness and the whole run stays a
        # pure function of the initial key.
        new_inner, new_ts = self.env.reset(inner.key)
        return self.finish(state, inner, ts, ep_ret, ep_len, new_inner, _reset_view(new_ts))

    def advance(self, state: AutoResetState, actions: jax.Array):
        """First half of :meth:`step`: the inner step and the running episode statistics.

        Returns ``(inner, ts, episode_return [n_agents], episode_length)``.
        """
        inner, ts = self.env.step(state.inner, actions)
        return inner, ts, state.episode_return + ts.reward, state.episode_length + 1

    def finish(self, state: AutoResetState, inner: Any, ts: Timestep, ep_ret: jax.Array, ep_len: jax.Array,
               new_inner: Any, new_view: tuple, selected: bool = False) -> tuple[AutoResetState, Timestep]:
        """Second half of :meth:`step`: switch to ``new_inner`` where ``ts`` ended the episode.

        ``new_inner`` / ``new_view`` (``(obs, comm, components)`` of the new episode's first
        timestep, see :func:`_reset_view`) are only read when the episode ended, so a
        batched caller may pass anything (e.g. the old state) for envs that did not end.
        ``selected=True``: the caller already made them the continuing state and view
        where the episode did not end (as :class:`Batched` does), so they are used as-is.
        """
        done = ts.done
        final_gs = self.env.global_state(inner)
        chosen = (new_inner, new_view)
        if not selected:
            chosen = _select(done, chosen, (inner, _reset_view(ts)))
        next_inner, (out_obs, comm, components) = chosen
        # Locality info describes the observation the agent will act on next.
        info = dict(ts.info)
        info[_comm_key(info)] = comm
        info["components"] = components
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

    @staticmethod
    def _with_final(ts: Timestep, final_obs, final_gs, state: AutoResetState) -> Timestep:
        info = dict(ts.info)
        info["final_obs"] = final_obs
        info["final_global_state"] = final_gs
        info.setdefault("episode_return", state.episode_return)
        info.setdefault("episode_length", state.episode_length)
        return ts.replace(info=info)


def _select(done: jax.Array, new: Any, old: Any) -> Any:
    """One env's pytree: ``new`` where its episode ended (``done``, scalar bool), else ``old``."""
    return jax.tree.map(lambda x, y: jnp.where(done, x, y), new, old)


def _comm_key(info: dict) -> str:
    """``"comm"`` (``[n, n]`` adjacency), or ``"comm_neighbours"`` (``[n, K]`` table) for swarm
    tasks, which store the communication graph sparsely."""
    return "comm" if "comm" in info else "comm_neighbours"


def _reset_view(ts: Timestep) -> tuple[jax.Array, jax.Array, jax.Array]:
    """What :meth:`AutoReset.finish` reads of a reset timestep: ``(obs, comm, components)``."""
    return ts.obs, ts.info[_comm_key(ts.info)], ts.info["components"]


class Batched(Wrapper):
    """``num_envs`` independent copies of ``env`` stepped together with ``jax.vmap``.

    All arrays gain a leading env axis ``[num_envs, ...]``. ``reset(key)`` splits one
    key into ``num_envs`` keys (deterministic in ``key``).

    **Compacted auto-reset.** Vmapping ``AutoReset.step`` evaluates a whole reset for
    every env at every step (``vmap`` turns the "episode ended?" branch into a select),
    which costs up to half of a step. When ``env`` is an :class:`AutoReset`, this class
    instead counts the envs whose episode ended and picks, with one ``lax.switch`` (only
    the chosen branch runs), the smallest of these resets that holds them:

    - none ended: no reset at all (most steps of tasks whose episodes end together at
      the time limit, e.g. catmouse-continuous under a weak policy);
    - at most ``c`` ended, for each capacity ``c`` of ``reset_capacity`` (default
      ``ceil(num_envs / 64)``, ``ceil(num_envs / 16)``, ``ceil(num_envs / 4)``, those of
      at least 8): gather those envs, reset only them and scatter the new episodes back;
    - more: reset all envs.

    Each env is still reset from its own key by the same function, so the results are
    those of ``vmap(AutoReset.step)``, bit for bit. Vmapping a ``Batched`` again (e.g.
    over training seeds) would turn the ``switch`` into a select of every branch: pass
    the outer ``vmap``'s ``axis_name`` as ``sync_axis`` so the branch is chosen once
    for all of them (``lax.pmax`` of the counts).

    Args:
        env: the env to batch (an :class:`AutoReset` for the compacted reset).
        num_envs: batch size, >= 1.
        reset_capacity: one capacity or a sequence of them (each >= 1; those >=
            ``num_envs`` are dropped: the full reset covers them). ``num_envs`` alone
            (or a list of it) means a full reset on every step with any ended episode.
        sync_axis: name of an enclosing ``vmap`` axis to choose the branch over.
        compact: False gives the plain ``vmap(env.step)`` (for A/B measurements and
            as the reference in tests).
    """

    def __init__(self, env: Env, num_envs: int, reset_capacity: int | Sequence[int] | None = None,
                 sync_axis: str | None = None, compact: bool = True):
        super().__init__(env)
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.num_envs = int(num_envs)
        if reset_capacity is None:
            # Partial resets of fewer than 8 envs save little and each branch is one more
            # vmapped reset to compile, so small batches get only "none" and "all".
            caps = [c for c in (-(-self.num_envs // d) for d in (64, 16, 4)) if c >= 8]
        elif isinstance(reset_capacity, (int, np.integer)):
            caps = [int(reset_capacity)]
        else:
            caps = [int(c) for c in reset_capacity]
        if reset_capacity is not None and (not caps or min(caps) < 1):
            raise ValueError(f"reset_capacity must be >= 1 (one int or a sequence of ints), "
                             f"got {reset_capacity}")
        #: Partial-reset sizes, ascending, each < num_envs (the full reset is always there).
        self.reset_capacities = tuple(sorted({c for c in caps if c < self.num_envs}))
        self.sync_axis = sync_axis
        self._compacted = bool(compact) and isinstance(env, AutoReset)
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
        if not self._compacted:
            return self._step(state, actions)
        env: AutoReset = self.env
        inner, ts, ep_ret, ep_len = jax.vmap(env.advance)(state, actions)
        done = ts.done
        n_done = jnp.sum(done.astype(jnp.int32))
        if self.sync_axis is not None:
            try:
                n_done = jax.lax.pmax(n_done, self.sync_axis)
            except NameError:  # not inside a vmap/shard_map with that axis name: nothing to sync
                pass
        base = (inner, _reset_view(ts))
        reset_one = lambda k: (lambda st, t: (st, _reset_view(t)))(*env.env.reset(k))

        # Every branch returns the state and view each env continues with (new episode
        # where it ended, else the old one), so finish() selects nothing again: on an H100
        # the second per-env select over state and observations was a tenth of a step.
        def compact(capacity):
            def run(_):
                # Indices of the ended envs, padded with num_envs (dropped by the scatter).
                idx = jnp.nonzero(done, size=capacity, fill_value=self.num_envs)[0]
                fresh = jax.vmap(reset_one)(inner.key[jnp.minimum(idx, self.num_envs - 1)])
                return jax.tree.map(lambda b, x: b.at[idx].set(x, mode="drop"), base, fresh)
            return run

        def full(_):
            return jax.vmap(_select)(done, jax.vmap(reset_one)(inner.key), base)

        # Branch 0: nothing ended, every env continues as it is.
        branches = [lambda _: base, *(compact(c) for c in self.reset_capacities), full]
        bounds = jnp.asarray([0, *self.reset_capacities], jnp.int32)
        which = jnp.sum(n_done > bounds)  # 0 when none ended, len(bounds) when all must reset
        next_inner, next_view = jax.lax.switch(which, branches, None)
        finish = functools.partial(env.finish, selected=True)
        return jax.vmap(finish)(state, inner, ts, ep_ret, ep_len, next_inner, next_view)

    def global_state(self, state) -> jax.Array:
        """``[num_envs, global_state_size]``."""
        return self._global(state)
