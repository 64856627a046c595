"""JaxMARL adapter: any swarm-bench task as a JaxMARL ``MultiAgentEnv``.

::

    from swarm_bench import jaxmarl as sbj
    env = sbj.make("catmouse-grid-v0", n_mice=3)         # task overrides, validated
    obs, state = env.reset(key)                          # obs: {"agent_0": [obs_dim], ...}
    obs, state, rewards, dones, infos = env.step(key, state, actions)   # auto-resets

It follows JaxMARL's contract (``jaxmarl.environments.multi_agent_env.MultiAgentEnv``,
whose subclass it is): agent-keyed dicts of arrays, ``reset(key) -> (obs, state)``,
``step(key, state, actions) -> (obs, state, rewards, dones, infos)`` with JaxMARL's own
auto-reset (a new episode from the step's key when ``dones["__all__"]``),
``observation_space(agent)`` / ``action_space(agent)`` as JaxMARL spaces (``Box`` with the
task's bounds, ``Discrete``), ``get_avail_actions``, ``agent_classes``, ``num_agents``,
``agents`` (``agent_0`` ...). Everything is jit- and vmap-able.

Underneath, the task's functional step runs on ``[n_agents, ...]`` arrays; the dicts are
built (and actions stacked) only at this boundary. The task's randomness comes from the
key in its state, so ``step``'s key only seeds the auto-reset. Episodes end for all agents
at once: ``dones[agent] == dones["__all__"]``. ``infos`` holds only ``[n_agents]`` arrays
(JaxMARL training scripts reshape every info entry to the actor count): ``terminated``,
``truncated``, ``components``, and the task's scalar info entries broadcast per agent; the
communication graph of the current observation is ``state.comm`` ``[n_agents, n_agents]``.

JaxMARL is optional. This module imports without it; :func:`make` needs
``pip install --no-deps jaxmarl==0.2.0 jaxtyping wadler-lindig`` (JaxMARL's package
``__init__`` imports all of its environments, so only ``multi_agent_env`` and ``spaces``
are loaded, through :func:`swarm_bench.compat.import_skipping_inits`).
"""

from __future__ import annotations

import functools
from typing import Any

INSTALL_HINT = ("swarm_bench.jaxmarl needs JaxMARL's env modules: "
                "pip install --no-deps jaxmarl==0.2.0 jaxtyping wadler-lindig")


def jaxmarl_modules():
    """JaxMARL's ``(multi_agent_env, spaces)`` modules, imported without its ``__init__``s.

    Raises ``ImportError`` starting with :data:`INSTALL_HINT` when they cannot be imported.
    """
    from swarm_bench.compat import import_skipping_inits

    return (import_skipping_inits("jaxmarl.environments.multi_agent_env", INSTALL_HINT),
            import_skipping_inits("jaxmarl.environments.spaces", INSTALL_HINT))


def make(task_id: str, **overrides: Any):
    """The task ``task_id`` (overrides validated like ``swarm_bench.make``) as a JaxMARL
    ``MultiAgentEnv`` (module docstring)."""
    return env_class()(task_id, **overrides)


def __getattr__(name: str):
    # ``SwarmJaxMARLEnv`` is built on first use: its base class comes from JaxMARL.
    if name == "SwarmJaxMARLEnv":
        return env_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def to_space(space, spaces_mod):
    """A Gymnasium ``Box``/``Discrete`` as the JaxMARL space of the same bounds."""
    import numpy as np

    if hasattr(space, "n"):
        return spaces_mod.Discrete(int(space.n))
    return spaces_mod.Box(np.asarray(space.low), np.asarray(space.high), tuple(space.shape),
                          np.dtype(space.dtype).type)


@functools.cache
def env_class():
    """Build (once) :class:`SwarmJaxMARLEnv`, a subclass of JaxMARL's ``MultiAgentEnv``."""
    import jax
    import jax.numpy as jnp
    from flax import struct

    from swarm_bench.core.locality import comm_adjacency

    mae, spaces_mod = jaxmarl_modules()

    @struct.dataclass
    class SwarmJaxMARLState:
        """Adapter state: the task's state and what the agents see of it.

        ``inner``: the task's state pytree; ``obs`` ``[n_agents, obs_dim]``; ``comm``
        ``[n_agents, n_agents]`` bool and ``components`` ``[n_agents]`` int32 (locality of
        ``obs``); ``done`` (bool, the last step ended the episode) and ``step`` (int32,
        steps in this episode), the fields of JaxMARL's base ``State``.
        """

        inner: Any
        obs: jax.Array
        comm: jax.Array
        components: jax.Array
        done: jax.Array
        step: jax.Array

    class SwarmJaxMARLEnv(mae.MultiAgentEnv):
        """A swarm-bench task behind JaxMARL's ``MultiAgentEnv`` interface (module docstring).

        Args:
            task_id: registered task id (``"catmouse-grid-v0"``).
            **overrides: task parameters, validated like ``swarm_bench.make``.
        """

        State = SwarmJaxMARLState

        def __init__(self, task_id: str, **overrides: Any):
            from swarm_bench import registry

            self.env = registry.make(task_id, **overrides)
            super().__init__(num_agents=self.env.num_agents)
            self.task_id, self.config_hash = self.env.task_id, self.env.config_hash
            obs_space, act_space = (to_space(s, spaces_mod)
                                    for s in (self.env.observation_space, self.env.action_space))
            self.observation_spaces = {a: obs_space for a in self.agents}
            self.action_spaces = {a: act_space for a in self.agents}
            if self.env.discrete_actions:
                self._avail_shape = (self.num_agents, int(self.env.action_space.n))
            else:
                self._avail_shape = (self.num_agents, int(self.env.action_space.shape[0]))

        # ------------------------------------------------------------ boundary
        def _wrap(self, inner, ts, done) -> SwarmJaxMARLState:
            steps = getattr(inner, "t", jnp.int32(0))
            return SwarmJaxMARLState(inner, ts.obs, comm_adjacency(ts.info), ts.info["components"],
                                     jnp.asarray(done, bool), jnp.asarray(steps, jnp.int32))

        def _dict(self, x: jax.Array) -> dict[str, jax.Array]:
            """``[n_agents, ...]`` -> ``{agent: [...]}`` (views at the boundary only)."""
            return {a: x[i] for i, a in enumerate(self.agents)}

        def _stack(self, actions: dict[str, jax.Array]) -> jax.Array:
            missing = [a for a in self.agents if a not in actions]
            if missing:
                raise ValueError(f"{self.task_id}: actions lack agents {missing}; pass one action "
                                 f"per agent of env.agents ({self.agents[0]!r} ...)")
            dtype = jnp.int32 if self.env.discrete_actions else jnp.float32
            a = jnp.stack([jnp.asarray(actions[a]) for a in self.agents]).astype(dtype)
            want = tuple(self.env.action_shape)
            if a.shape != want:
                raise ValueError(f"{self.task_id}: stacked actions have shape {a.shape}, expected "
                                 f"{want} (one {self.env.action_space} action per agent)")
            return a

        # ------------------------------------------------------------ JaxMARL API
        @functools.partial(jax.jit, static_argnums=(0,))
        def reset(self, key: jax.Array):
            """Start an episode from ``key``; returns ``({agent: obs [obs_dim]}, state)``."""
            inner, ts = self.env.reset(key)
            state = self._wrap(inner, ts, False)
            return self._dict(state.obs), state

        def step_env(self, key: jax.Array, state: SwarmJaxMARLState, actions: dict[str, jax.Array]):
            """One task step without auto-reset (JaxMARL's ``step`` adds it); ``key`` unused:
            the task draws from the key in its state."""
            inner, ts = self.env.step(state.inner, self._stack(actions))
            done = ts.terminated | ts.truncated
            new = self._wrap(inner, ts, done)
            n = self.num_agents
            dones = {a: done for a in self.agents}
            dones["__all__"] = done
            # Scalars only (by shape alone, a [n_mice] entry could pass for a per-agent one).
            infos = {k: jnp.broadcast_to(v, (n,)) for k, v in ts.info.items() if jnp.ndim(v) == 0}
            infos["components"] = ts.info["components"]
            infos["terminated"] = jnp.broadcast_to(ts.terminated, (n,))
            infos["truncated"] = jnp.broadcast_to(ts.truncated, (n,))
            return self._dict(new.obs), new, self._dict(ts.reward), dones, infos

        def get_obs(self, state: SwarmJaxMARLState) -> dict[str, jax.Array]:
            """``{agent: obs [obs_dim]}`` of ``state``."""
            return self._dict(state.obs)

        @functools.partial(jax.jit, static_argnums=(0,))
        def get_avail_actions(self, state: SwarmJaxMARLState) -> dict[str, jax.Array]:
            """``{agent: bool [n_actions]}``: every action is always allowed (moves off the
            grid leave the agent in place); for Box actions, one True per action dimension."""
            return self._dict(jnp.ones(self._avail_shape, bool))

        def get_global_state(self, state: SwarmJaxMARLState) -> jax.Array:
            """``[global_state_size]`` float32: the task's global state (centralised critics)."""
            return self.env.global_state(state.inner)

        @property
        def name(self) -> str:
            """The versioned task id."""
            return self.task_id

        @property
        def agent_classes(self) -> dict[str, list[str]]:
            """One class: all agents are the same kind (``{"agent": agents}``)."""
            return {"agent": list(self.agents)}

    return SwarmJaxMARLEnv
