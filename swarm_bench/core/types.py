"""The functional environment contract every swarm-bench task implements.

An environment is an object holding only static configuration (shapes, constants,
compiled models). All dynamic data lives in an immutable ``state`` pytree that carries
its own PRNG key, so ``reset`` and ``step`` are pure functions that can be
``jax.jit``-ed and ``jax.vmap``-ed::

    env = swarm_bench.make("catmouse-grid")
    state, ts = env.reset(jax.random.key(0))
    state, ts = env.step(state, actions)      # actions: [n_agents, *action_shape]

Arrays carry a leading agent axis; there are no per-agent dicts in the core.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class Timestep:
    """What an environment returns after ``reset`` or ``step``.

    Attributes:
        obs: ``[n_agents, obs_dim]`` float32 local observations (agent i sees row i).
        reward: ``[n_agents]`` float32 reward of each agent for the last transition
            (zeros after ``reset``).
        terminated: scalar bool, the episode ended by the task's rules (all mice caught,
            all trees cut, non-finite physics). Do not bootstrap.
        truncated: scalar bool, the episode hit its time limit while not terminated.
            Bootstrap from the value of ``obs``.
        info: dict of arrays. Always holds ``comm`` ``[n_agents, n_agents]`` bool (the
            communication adjacency, no self loops) and ``components`` ``[n_agents]``
            int32 (agents with the same label form one connected component of ``comm``,
            the paper's partition C_t; the label is the smallest agent index of the
            component). Tasks add their own entries (documented in their task cards).
    """

    obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    info: dict[str, Any]

    @property
    def done(self) -> jax.Array:
        """Scalar bool: the episode is over (terminated or truncated)."""
        return jnp.logical_or(self.terminated, self.truncated)


class Env:
    """Base class of the functional API (see the module docstring).

    Subclasses set ``num_agents``, ``observation_space``, ``action_space`` and
    ``global_state_size`` in ``__init__`` (computed from their config, never
    hard-coded) and implement ``reset``, ``step`` and ``global_state``.
    ``observation_space`` and ``action_space`` are the spaces of ONE agent; the arrays
    exchanged with the env stack them along a leading agent axis.
    """

    #: Registered id with version, e.g. ``"catmouse-grid-v0"``; set by the registry.
    task_id: str = "unregistered"
    #: Hash of the resolved task config (see ``swarm_bench.registry.config_hash``).
    config_hash: str = ""
    num_agents: int
    observation_space: Any
    action_space: Any
    global_state_size: int
    #: True when one agent's observation has the same layout and meaning at every number of
    #: agents and targets (e.g. K nearest neighbours, no one-hot id), so a policy trained at
    #: one swarm size can be evaluated at another (``swarm-bench eval RUN --override``).
    obs_size_invariant: bool = False

    def reset(self, key: jax.Array) -> tuple[Any, Timestep]:
        """Start an episode from ``key``; returns ``(state, timestep)``."""
        raise NotImplementedError

    def step(self, state: Any, actions: jax.Array) -> tuple[Any, Timestep]:
        """Advance one control step with ``actions`` ``[n_agents, *action_shape]``."""
        raise NotImplementedError

    def global_state(self, state: Any) -> jax.Array:
        """Flat ``[global_state_size]`` float32 view of the full state (for critics)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ helpers
    @property
    def discrete_actions(self) -> bool:
        """True when each agent picks one of ``action_space.n`` integers."""
        return hasattr(self.action_space, "n")

    @property
    def action_shape(self) -> tuple[int, ...]:
        """Shape of the joint action array, ``(n_agents, *per_agent_shape)``."""
        return (self.num_agents, *tuple(self.action_space.shape or ()))

    def check_actions(self, actions: Any) -> jax.Array:
        """Validate ``actions`` at trace time and return them as a JAX array.

        Raises ``ValueError`` naming the expected shape/dtype when they do not match.
        When the values are concrete (not traced), NaN/inf continuous actions are
        rejected too; under ``jit`` non-finite actions are replaced by zeros by the
        task and counted in ``info["invalid_actions"]``.
        """
        actions = jnp.asarray(actions)
        want = self.action_shape
        if tuple(actions.shape) != want:
            raise ValueError(
                f"{self.task_id}: actions have shape {tuple(actions.shape)}, expected {want} "
                f"(n_agents={self.num_agents}, per-agent action space {self.action_space}). "
                "Stack one action per agent along the first axis."
            )
        if self.discrete_actions:
            if not jnp.issubdtype(actions.dtype, jnp.integer):
                raise ValueError(
                    f"{self.task_id}: discrete actions must be integers in "
                    f"[0, {self.action_space.n}), got dtype {actions.dtype}. "
                    "Cast with actions.astype(jnp.int32)."
                )
        else:
            if not jnp.issubdtype(actions.dtype, jnp.floating):
                raise ValueError(
                    f"{self.task_id}: continuous actions must be floating point, got dtype "
                    f"{actions.dtype}. Cast with actions.astype(jnp.float32)."
                )
            if not isinstance(actions, jax.core.Tracer):
                if not bool(np.all(np.isfinite(np.asarray(actions)))):
                    raise ValueError(
                        f"{self.task_id}: actions contain NaN or inf. Check the policy output "
                        "(e.g. a diverged network) before stepping the environment."
                    )
        return actions

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.task_id} agents={self.num_agents}>"


#: Prefix of the per-term reward entries of ``ts.info`` (``info["reward/catch"]`` ...).
REWARD_TERM_PREFIX = "reward/"


def reward_terms_info(terms: dict[str, jax.Array], n_agents: int) -> dict[str, jax.Array]:
    """``ts.info`` entries ``reward/<term>`` (``[n_agents]`` float32) of a task's reward terms.

    ``terms`` maps a term name (``"catch"``, ``"step_cost"``, ``"shaping"``, ...) to its
    per-agent contribution; scalars are broadcast. The task's reward is
    :func:`total_reward` of the same dict, so the entries always add up to it.
    """
    return {REWARD_TERM_PREFIX + k: jnp.broadcast_to(jnp.asarray(v, jnp.float32), (n_agents,))
            for k, v in terms.items()}


def total_reward(terms: dict[str, jax.Array], n_agents: int) -> jax.Array:
    """``[n_agents]`` float32 sum of the reward terms, in the dict's order.

    The order is the order in which each task always added its terms, so the total is
    bit-identical to the task's reward before terms were reported separately.
    """
    out = None
    for v in terms.values():
        out = v if out is None else out + v
    return jnp.broadcast_to(jnp.asarray(out, jnp.float32), (n_agents,))


# --- stepping past the end of an episode ----------------------------------------------
# The functional envs do not reset themselves (AutoReset does, for trainers). A step taken
# from a state whose episode had already ended (time limit reached, or terminated) is a
# no-op: the state is held as it was, every reward term is zero and ``ts.terminated`` /
# ``ts.truncated`` stay as they were at the end, so a loop that forgets to reset earns
# nothing after the end instead of silently collecting rewards past truncation. Both
# helpers are a select per array: jit/vmap-compatible, and bit-identical to the plain step
# wherever the episode has not ended (the pinned rollout digests are unchanged).

def hold_after_end(ended: jax.Array, old: Any, new: Any) -> Any:
    """``new`` (a state pytree), or ``old`` unchanged where ``ended`` (scalar bool) is set."""
    return jax.tree.map(lambda a, b: jax.lax.select(ended, a, b), old, new)


def zero_after_end(ended: jax.Array, terms: dict[str, Any]) -> dict[str, jax.Array]:
    """The reward ``terms`` (per-agent arrays or scalars), each zero where ``ended`` is set."""
    return {k: jnp.where(ended, jnp.zeros_like(jnp.asarray(v, jnp.float32)), v) for k, v in terms.items()}


def sanitize_continuous(actions: jax.Array, low: float, high: float) -> tuple[jax.Array, jax.Array]:
    """Clip continuous ``actions`` to ``[low, high]`` and zero non-finite entries.

    Returns ``(clean_actions, n_invalid)`` where ``n_invalid`` is the int32 count of
    non-finite entries that were replaced (reported in ``info["invalid_actions"]``).
    """
    finite = jnp.isfinite(actions)
    clean = jnp.clip(jnp.where(finite, actions, 0.0), low, high).astype(jnp.float32)
    return clean, jnp.sum(~finite).astype(jnp.int32)


@struct.dataclass
class LocalityView:
    """Where everything is, in the task's own units, for beliefs and scripted policies.

    Every task implements ``env.locality_view(state) -> LocalityView``. Together with
    the static attributes ``env.obs_radius``, ``env.comm_radius``, ``env.metric``
    (``"chebyshev"`` or ``"euclidean"``) and ``env.world_size`` (grid side in cells, or
    arena side length in metres; positions lie in ``[0, world_size)`` on grids and
    ``[0, world_size]`` in the continuous arena) it is enough to recompute which agent
    sees which entity with :mod:`swarm_bench.core.locality`.

    Attributes:
        agent_pos: ``[n_agents, 2]`` float32 agent positions (grid: (row, col) cells).
        target_pos: ``[n_targets, 2]`` float32 target positions (mice or trees).
        target_active: ``[n_targets]`` bool, target still in the game (not caught/cut).
        target_value: ``[n_targets]`` float32 task-specific per-target value (tree
            strength in Lumberjacks, 1 for mice).
    """

    agent_pos: jax.Array
    target_pos: jax.Array
    target_active: jax.Array
    target_value: jax.Array
