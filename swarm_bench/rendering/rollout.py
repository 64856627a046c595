"""Play episodes of a policy and keep every state, for :func:`~swarm_bench.rendering.render`.

One episode is one jitted ``lax.scan`` over the episode limit (static shapes); once the
episode is done its state is frozen, and the host keeps only the steps up to the end.
Episodes follow one another on the time axis (``t`` restarts at 0).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarm_bench.evaluation import _wants_state


@dataclasses.dataclass
class Trajectory:
    """Stacked states and rewards of one or more episodes.

    Attributes:
        states: env states (JAX arrays) with a leading time axis ``T``: the reset state,
            then one per step.
        rewards: ``[T, n_agents]`` float32 reward received on arriving at each state (0 at
            each reset).
        lengths: steps of each episode (``T = sum(lengths) + episodes``).
    """

    states: Any
    rewards: np.ndarray
    lengths: list[int]


def _episode_fn(env, act_fn, horizon: int):
    pass_state = _wants_state(act_fn)

    def run(params, key):
        k_reset, k_act = jax.random.split(key)
        state, ts = env.reset(k_reset)

        def step(carry, k):
            state, ts, done = carry
            kw = {"state": state} if pass_state else {}
            actions = act_fn(params, ts.obs, env.global_state(state), k, **kw)
            nstate, nts = env.step(state, actions)
            # Frozen after the end: the host cuts the trajectory there anyway.
            keep = lambda new, old: jax.tree.map(lambda a, b: jnp.where(done, b, a), new, old)
            nstate, nts = keep(nstate, state), keep(nts, ts)
            return (nstate, nts, done | nts.done), (nstate, nts.reward, done | nts.done)

        _, (states, rewards, dones) = jax.lax.scan(step, (state, ts, jnp.bool_(False)),
                                                   jax.random.split(k_act, horizon))
        return state, states, rewards, dones

    return jax.jit(run)


def rollout(env: Any, act_fn: Callable[..., jax.Array], params: Any = None, key: jax.Array | None = None,
            episodes: int = 1, max_steps: int | None = None) -> Trajectory:
    """Play ``episodes`` episodes of ``act_fn`` on ``env`` and keep every state.

    Args:
        env: the task (not auto-reset; belief-wrapped is fine).
        act_fn: ``act_fn(params, obs [n_agents, obs_dim], global_state, key[, state=])
            -> actions`` as in :mod:`swarm_bench.evaluation` (scripted policies from
            :mod:`swarm_bench.policies`, or ``load_policy(run).act_fn``).
        params: passed to ``act_fn`` (``None`` for scripted policies).
        key: PRNG key; episode ``i`` uses ``fold_in(key, i)`` (default ``key(0)``).
        episodes: how many episodes, one after another on the time axis.
        max_steps: episode limit (default ``env.cfg.max_steps``).
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    horizon = int(max_steps if max_steps is not None else env.cfg.max_steps)
    if horizon < 1:
        raise ValueError(f"max_steps must be >= 1, got {horizon}")
    key = jax.random.key(0) if key is None else key
    run = _episode_fn(env, act_fn, horizon)
    parts, rewards, lengths = [], [], []
    for i in range(episodes):  # host loop over episodes; each one is a single jitted scan
        s0, states, rew, dones = run(params, jax.random.fold_in(key, i))
        dones = np.asarray(dones)
        n = int(np.argmax(dones)) + 1 if dones.any() else horizon
        # States stay JAX arrays: they hold typed PRNG keys, which NumPy cannot.
        parts.append(jax.tree.map(lambda a, b, n=n: jnp.concatenate([a[None], b[:n]]), s0, states))
        rewards.append(np.concatenate([np.zeros((1, env.num_agents), np.float32), np.asarray(rew)[:n]]))
        lengths.append(n)
    states = jax.tree.map(lambda *xs: jnp.concatenate(xs), *parts)
    return Trajectory(states, np.concatenate(rewards), lengths)
