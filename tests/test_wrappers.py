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


def _random_rollout(benv, steps: int, key_seed: int = 2):
    """Scan ``steps`` random-action steps of a Batched env; stacked outputs a learner reads."""
    n_envs, shape, n_act = benv.num_envs, benv.env.action_shape, benv.action_space.n

    def body(st, k):
        st, ts = benv.step(st, jax.random.randint(k, (n_envs, *shape), 0, n_act))
        return st, (ts.obs, ts.reward, ts.terminated, ts.truncated, ts.info["final_obs"],
                    ts.info["final_global_state"], ts.info["episode_return"], ts.info["episode_length"],
                    ts.info["components"])

    st, _ = benv.reset(jax.random.key(1))
    return jax.lax.scan(body, st, jax.random.split(jax.random.key(key_seed), steps))[1]


def test_compacted_autoreset_is_bit_identical_to_full_reset():
    """Every branch (no reset, each partial size, all) gives vmap(AutoReset.step)'s outputs."""
    env = swarm_bench.make("catmouse-grid", max_steps=9, n_mice=1)  # early catches: varied counts
    full = Batched(AutoReset(env), 24, compact=False)
    compact = Batched(AutoReset(env), 24, reset_capacity=(1, 3))
    assert compact.reset_capacities == (1, 3)
    assert Batched(AutoReset(env), 24).reset_capacities == ()  # ceil(24 / 64, / 16, / 4) all < 8
    assert Batched(AutoReset(env), 4096).reset_capacities == (64, 256, 1024)
    assert Batched(AutoReset(env), 100).reset_capacities == (25,)
    assert Batched(AutoReset(env), 4, reset_capacity=[4, 9]).reset_capacities == ()  # full reset only
    a = jax.jit(lambda: _random_rollout(full, 40))()
    b = jax.jit(lambda: _random_rollout(compact, 40))()
    done = np.asarray(a[2] | a[3]).sum(axis=1)
    # Every branch ran: steps with no ended env, 1, 2..3 (partial resets) and more (full).
    assert np.any(done == 0) and np.any(done == 1) and np.any((done > 1) & (done <= 3)) and np.any(done > 3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_compacted_autoreset_syncs_over_a_named_vmap():
    """Under vmap(axis_name=...) the branch is chosen once for all members, same results."""
    env = swarm_bench.make("catmouse-grid", max_steps=5, n_mice=1)  # one mouse: frequent early ends
    benv = Batched(AutoReset(env), 8, reset_capacity=4, sync_axis="seeds")

    def one(seed):
        return _random_rollout(benv, 12, key_seed=seed)

    both = jax.jit(jax.vmap(one, axis_name="seeds"))(jnp.arange(2))
    plain = Batched(AutoReset(env), 8, compact=False)
    ref = jax.jit(jax.vmap(lambda seed: _random_rollout(plain, 12, key_seed=seed)))(jnp.arange(2))
    # Outside any named vmap, sync_axis is ignored (the axis name is unbound).
    alone = jax.jit(lambda: _random_rollout(benv, 12, key_seed=1))()
    done = np.asarray(ref[2] | ref[3]).sum(axis=-1)  # [seed, step]
    # Some step needed the full reset in one member only: the shared branch mattered.
    assert np.any((done[0] > 4) != (done[1] > 4)) and np.any((done > 0) & (done <= 4))
    for x, y, z in zip(both, ref, alone, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
        np.testing.assert_array_equal(np.asarray(x)[1], np.asarray(z))
    with pytest.raises(ValueError, match="reset_capacity"):
        Batched(AutoReset(env), 8, reset_capacity=0)


def _plain_leaves(tree) -> list[np.ndarray]:
    """The leaves of a state as numpy arrays (PRNG keys as their key data)."""
    is_key = lambda x: jnp.issubdtype(x.dtype, jax.dtypes.prng_key)
    return [np.asarray(jax.random.key_data(x) if is_key(x) else x) for x in jax.tree.leaves(tree)]


@pytest.mark.parametrize("task", ["catmouse-grid-v0", "lumberjacks-grid-v0"])
def test_stepping_past_the_end_holds_the_episode_and_pays_nothing(task):
    # Gymnasium/JaxMARL users expect no reward after the end: the bare step holds an ended
    # episode (core/types.hold_after_end), under jit, and pays zero in every reward term.
    # (The continuous tasks: tests/test_catmouse_continuous.py and test_catmouse_swarm.py.)
    env = swarm_bench.make(task, max_steps=2)
    step = jax.jit(env.step)
    state, ts = jax.jit(env.reset)(jax.random.key(0))
    actions = jnp.ones(env.action_shape, jnp.int32)
    for _ in range(2):
        state, ts = step(state, actions)
    assert bool(ts.truncated) and not bool(ts.terminated) and float(jnp.sum(jnp.abs(ts.reward))) > 0
    ended = state
    for _ in range(3):
        state, after = step(state, actions)
        assert float(jnp.max(jnp.abs(after.reward))) == 0.0
        terms = [v for k, v in after.info.items() if k.startswith("reward/")]
        assert terms and all(float(jnp.max(jnp.abs(v))) == 0.0 for v in terms)
        assert bool(after.truncated) and not bool(after.terminated)
        np.testing.assert_array_equal(np.asarray(after.obs), np.asarray(ts.obs))
    for a, b in zip(_plain_leaves(ended), _plain_leaves(state), strict=True):  # the whole state held
        np.testing.assert_array_equal(a, b)
