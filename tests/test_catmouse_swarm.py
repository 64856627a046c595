"""Size-invariant local observations (catmouse-continuous v0/v1 ``obs="local"``) and the
catmouse-swarm task: sparse searches equal the dense rules, physics equals MJX, transfer."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench

K = 3


def _reference_local(env, state):
    """Numpy re-statement of the local observation of the task card."""
    c, n = env.cfg, env.num_agents
    pos = np.asarray(state.qpos, np.float64).reshape(-1, 2)
    vel = np.asarray(state.qvel, np.float64).reshape(-1, 2)
    caught = np.asarray(state.caught)
    top_m = max(c.mouse_speed, c.mouse_wander_speed)
    rows = []
    for i in range(n):
        row = [pos[i] / c.arena_size, vel[i] / c.cat_max_speed]
        for group, closing in (("cats", 2 * c.cat_max_speed), ("mice", c.cat_max_speed + top_m)):
            if group == "cats":
                idx = [j for j in range(n) if j != i]
            else:
                idx = [n + j for j in range(env.n_mice) if not caught[j]]
            d = [(np.float32(np.hypot(*(pos[j] - pos[i]).astype(np.float32))), j) for j in idx]
            near = sorted((dj, j) for dj, j in d if dj <= c.obs_radius)[:K]
            for s in range(K):
                if s < len(near):
                    j = near[s][1]
                    row += [(pos[j] - pos[i]) / c.obs_radius, (vel[j] - vel[i]) / closing, [1.0]]
                else:
                    row += [np.zeros(5)]
        rows.append(np.concatenate(row))
    return np.stack(rows)


@pytest.fixture(scope="module")
def v0_local():
    """Two sizes of v0 with local observations in a crowded arena (many neighbours), after a
    few random steps so velocities are nonzero and some mice are caught."""
    out = {}
    for n, m in ((5, 7), (9, 4)):
        env = swarm_bench.make("catmouse-continuous-v0", n_cats=n, n_mice=m, arena_size=1.5, obs="local",
                               k_neighbours=K, catch_radius=0.15)
        state, _ = env.reset(jax.random.key(n))
        step = jax.jit(env.step)
        for t in range(4):
            state, ts = step(state, jax.random.uniform(jax.random.key(t), (n, 2), minval=-1, maxval=1))
        # Two mice caught (hidden from every cat from now on); the observation of that state.
        state = state.replace(caught=state.caught.at[:2].set(True))
        ts = ts.replace(obs=jax.jit(env._get_obs)(state))
        out[(n, m)] = (env, state, ts)
    return out


def test_local_observation_is_size_invariant_and_matches_the_card(v0_local):
    dims = {env.obs_dim for env, _, _ in v0_local.values()}
    assert dims == {4 + 10 * K}
    for env, state, ts in v0_local.values():
        assert env.observation_space.shape == (env.obs_dim,) and ts.obs.shape == (env.num_agents, env.obs_dim)
        np.testing.assert_allclose(ts.obs, _reference_local(env, state), rtol=1e-5, atol=1e-6)
        assert env.observation_space.contains(np.asarray(ts.obs[0]))
        assert int(ts.info["neighbour_overflow"]) == 0
    seen = np.concatenate([np.asarray(ts.obs[:, 4 + 4::5]) for _, _, ts in v0_local.values()])
    assert seen.min() == 0 and seen.max() == 1          # both full and padded slots occur
    # Hiding caught mice matters here: uncatching them changes what the cats see.
    env, state, ts = v0_local[(5, 7)]
    uncaught = jax.jit(env._get_obs)(state.replace(caught=jnp.zeros_like(state.caught)))
    assert not np.array_equal(uncaught, ts.obs)


def test_local_grid_search_equals_dense_and_id_on_request(v0_local):
    env, state, ts = v0_local[(9, 4)]
    for search in ("grid", "dense"):
        other = swarm_bench.make("catmouse-continuous-v0", **{**dataclasses.asdict(env.cfg),
                                                                "neighbour_search": search})
        np.testing.assert_array_equal(jax.jit(other._get_obs)(state), ts.obs)
    with_id = swarm_bench.make("catmouse-continuous-v0", **{**dataclasses.asdict(env.cfg), "obs_id": True})
    obs = jax.jit(with_id._get_obs)(state)
    assert with_id.obs_dim == 4 + 9 + 10 * K
    np.testing.assert_array_equal(obs[:, 4:13], np.eye(9))
    np.testing.assert_array_equal(np.delete(np.asarray(obs), np.s_[4:13], axis=1), ts.obs)


def test_default_observation_is_still_dense():
    env = swarm_bench.make("catmouse-continuous-v0", n_cats=3, n_mice=2)
    assert env.cfg.obs == "dense" and env.obs_dim == 4 + 3 + 3 * 2 + 4 * 2
    assert swarm_bench.make("catmouse-continuous-v0").config_hash == \
        swarm_bench.make("catmouse-continuous-v0", obs="dense", k_neighbours=4).config_hash


def test_v1_local_observation_keeps_its_obstacle_features():
    kw = dict(n_cats=4, n_mice=3, arena_size=3.0, k_neighbours=K, n_obstacles=2, obstacle_features=2)
    local = swarm_bench.make("catmouse-continuous-v1", obs="local", **kw)
    dense = swarm_bench.make("catmouse-continuous-v1", **kw)
    assert local.obs_dim == 4 + 10 * K + 4 * 2
    bigger = swarm_bench.make("catmouse-continuous-v1", obs="local", **{**kw, "n_cats": 6})
    assert bigger.obs_dim == local.obs_dim
    reset = jax.jit(lambda k: (local.reset(k), dense.reset(k)))
    (state, ts), (_, ts_dense) = reset(jax.random.key(1))
    np.testing.assert_array_equal(ts.obs[:, -8:], ts_dense.obs[:, -8:])     # same obstacle block
    np.testing.assert_allclose(ts.obs[:, :-8], _reference_local(local, state), rtol=1e-5, atol=1e-6)
