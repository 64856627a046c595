"""Declared observation/global-state bounds hold on rollouts and reach the adapters.

Rollouts mix random, scripted-greedy and constant actions (the constant ones drive
continuous cats to top speed and into the walls), with auto-reset, so first and last
observations of episodes are covered too. The bounds are the task's, the values are
not touched (tests/test_rollout_digests.py pins them).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from space_bounds import UNBOUNDED

import swarm_bench
from swarm_bench.core.spaces import layout_box
from swarm_bench.core.wrappers import AutoReset
from swarm_bench.gymnasium import SwarmGymEnv, SwarmVectorEnv, global_state_space

CASES = [
    ("catmouse-grid-v0", {}),
    ("catmouse-grid-v0", {"grid_size": 5, "n_cats": 4, "n_mice": 5, "obs_radius": 2, "max_steps": 30}),
    ("lumberjacks-grid-v0", {"n_agents": 4, "n_trees": 6, "max_steps": 30}),
    ("catmouse-continuous-v0", {"n_cats": 3, "n_mice": 3, "obs_radius": 1.5, "max_steps": 60}),
]
ENVS, STEPS = 9, 90


def rollout(env, key):
    """``ENVS`` episodes-with-resets of ``STEPS`` steps; env ``i`` plays policy ``i % 3``
    (random, greedy, constant). Returns obs ``[T+1, E, N, D]`` and global states ``[T+1, E, G]``."""
    env = AutoReset(env)
    shape = env.action_shape

    def act(state, k, policy):
        if env.discrete_actions:
            rand = jax.random.randint(k, shape, 0, env.action_space.n)
            const = jnp.ones(shape, rand.dtype)
        else:
            low, high = env.action_space.low, env.action_space.high
            rand = jax.random.uniform(k, shape, minval=low, maxval=high)
            const = jnp.broadcast_to(jnp.asarray(high, jnp.float32), shape)  # full force, one corner
        greedy = env.greedy_actions(state, k).astype(rand.dtype)
        return jnp.select([policy == 0, policy == 1], [rand, greedy], const)

    def one(key, policy):
        k0, k1 = jax.random.split(key)
        state, ts = env.reset(k0)

        def body(state, k):
            state, ts = env.step(state, act(state, k, policy))
            return state, (ts.obs, env.global_state(state))

        _, (obs, gs) = jax.lax.scan(body, state, jax.random.split(k1, STEPS))
        return (jnp.concatenate([ts.obs[None], obs]),
                jnp.concatenate([env.global_state(state)[None], gs]))

    obs, gs = jax.jit(jax.vmap(one))(jax.random.split(key, ENVS), jnp.arange(ENVS) % 3)
    return np.asarray(obs).swapaxes(0, 1), np.asarray(gs).swapaxes(0, 1)


def assert_inside(x: np.ndarray, space, what: str) -> None:
    flat = x.reshape(-1, space.shape[0])
    below, above = flat < space.low, flat > space.high
    for bad, side in [(below, "low"), (above, "high")]:
        if bad.any():
            feature = int(np.argwhere(bad)[0][1])
            raise AssertionError(f"{what}: feature {feature} = {flat[bad.any(1)][0, feature]} is outside "
                                 f"[{space.low[feature]}, {space.high[feature]}] ({side})")


@pytest.mark.parametrize(("task_id", "overrides"), CASES, ids=lambda c: str(c))
def test_rollouts_stay_inside_declared_bounds(task_id, overrides):
    env = swarm_bench.make(task_id, **overrides)
    obs_space, gs_space = env.observation_space, env.global_state_space
    for space in (obs_space, gs_space):
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
        assert space.dtype == np.float32
    assert obs_space.shape == (env.observation_space.shape[0],)
    assert gs_space.shape == (env.global_state_size,)
    obs, gs = rollout(env, jax.random.key(0))
    assert obs.shape[-1] == obs_space.shape[0] and gs.shape[-1] == gs_space.shape[0]
    assert_inside(obs, obs_space, f"{task_id} observation")
    assert_inside(gs, gs_space, f"{task_id} global state")
    # Not vacuous: the rollouts use the range (each bound is reached by some feature).
    assert np.isclose(obs.max(axis=(0, 1, 2)), obs_space.high).any()
    assert np.isclose(gs.min(axis=(0, 1)), gs_space.low).any()


@pytest.mark.parametrize("task_id", sorted(set(swarm_bench.task_ids()) - set(UNBOUNDED)))
def test_adapters_expose_the_task_bounds(task_id):
    env = swarm_bench.make(task_id)
    assert SwarmGymEnv(task_id).observation_space == env.global_state_space
    venv = SwarmVectorEnv(task_id, num_envs=2)  # nothing is compiled before reset/step
    assert venv.single_observation_space == env.global_state_space
    np.testing.assert_array_equal(venv.observation_space.high[1], env.global_state_space.high)


def test_layout_box():
    box = layout_box([(2, 0, 1), (0, -5, 5), (1, -1, 3)])
    np.testing.assert_array_equal(box.low, [0, 0, -1])
    np.testing.assert_array_equal(box.high, [1, 1, 3])
    assert box.dtype == np.float32 and box.shape == (3,)
    with pytest.raises(ValueError, match="low <= high"):
        layout_box([(2, 1, 0)])


def test_a_declared_global_space_of_the_wrong_size_is_an_error():
    """E.g. a subclass task that lengthens its parent's global state but inherits its space."""
    env = swarm_bench.make("catmouse-grid-v0")
    env.global_state_size += 3
    with pytest.raises(ValueError, match=r"global_state_space has shape \(37,\) but global_state_size is 40"):
        global_state_space(env)
