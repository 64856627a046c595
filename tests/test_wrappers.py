"""AutoReset and Batched: final observations, episode statistics, determinism."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.core.wrappers import AutoReset, Batched


def test_autoreset_keeps_final_obs_and_starts_new_episode():
    env = AutoReset(swarm_bench.make("catmouse-grid", max_steps=3, grid_size=8, n_mice=1))
    state, ts = env.reset(jax.random.key(0))
    stay = jnp.zeros(2, jnp.int32)
    inner = env.env
    for _ in range(3):
        prev_inner = state.inner
        state, ts = env.step(state, stay)
    # The third step ends the episode (by truncation, or by a catch if a mouse wandered in).
    assert bool(ts.truncated) or bool(ts.terminated)
    raw_state, raw_ts = inner.step(prev_inner, stay)
    np.testing.assert_array_equal(ts.info["final_obs"], raw_ts.obs)
    np.testing.assert_array_equal(ts.info["final_global_state"], inner.global_state(raw_state))
    assert int(state.inner.t) == 0  # a new episode started
    assert not np.array_equal(ts.obs, raw_ts.obs)
    assert int(ts.info["episode_length"]) == 3
    np.testing.assert_allclose(ts.info["episode_return"], state.last_return)
    assert float(state.episode_return.sum()) == 0.0


def test_autoreset_episode_return_sums_rewards():
    env = AutoReset(swarm_bench.make("catmouse-grid", max_steps=5))
    state, _ = env.reset(jax.random.key(1))
    total = np.zeros(2)
    for t in range(5):
        state, ts = env.step(state, jnp.array([t % 9, (t + 3) % 9], jnp.int32))
        total += np.asarray(ts.reward)
        if bool(ts.done):
            break
    np.testing.assert_allclose(ts.info["episode_return"], total, rtol=1e-6)
    assert bool(ts.done)


def test_batched_shapes_and_determinism():
    env = Batched(AutoReset(swarm_bench.make("catmouse-grid")), 16)
    step = jax.jit(env.step)

    def run(seed):
        state, ts = env.reset(jax.random.key(seed))
        rs = []
        for t in range(12):
            a = jax.random.randint(jax.random.key(t), (16, 2), 0, 9)
            state, ts = step(state, a)
            rs.append(np.asarray(ts.reward))
        return np.stack(rs), ts

    r1, ts = run(0)
    r2, _ = run(0)
    r3, _ = run(1)
    np.testing.assert_array_equal(r1, r2)
    assert not np.array_equal(r1, r3)
    assert ts.obs.shape == (16, 2, env.observation_space.shape[0])
    assert ts.info["comm"].shape == (16, 2, 2)
    assert env.global_state(env.reset(jax.random.key(0))[0]).shape == (16, env.global_state_size)
    with pytest.raises(ValueError, match="num_envs, n_agents"):
        env.step(env.reset(jax.random.key(0))[0], jnp.zeros((15, 2), jnp.int32))


def test_autoreset_forwards_state_methods_to_the_running_episode():
    inner = swarm_bench.make("catmouse-grid")
    env = AutoReset(inner)
    state, _ = env.reset(jax.random.key(2))
    view = env.locality_view(state)
    np.testing.assert_array_equal(view.agent_pos, inner.locality_view(state.inner).agent_pos)
    key = jax.random.key(5)
    np.testing.assert_array_equal(env.greedy_actions(state, key), inner.greedy_actions(state.inner, key))
