"""Size-invariant local observations (catmouse-continuous v0/v1 ``obs="local"``) and the
catmouse-swarm task: sparse searches equal the dense rules, physics equals MJX, transfer."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.core.locality import comm_adjacency, communication_graph, connected_components
from swarm_bench.core.wrappers import AutoReset, Batched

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
    """Two sizes of v0 with local observations in a crowded arena (many neighbours): reset
    states given random velocities and two caught mice (observations depend on the state
    only, so no physics step needs compiling)."""
    out = {}
    for n, m in ((5, 7), (9, 4)):
        env = swarm_bench.make("catmouse-continuous-v0", n_cats=n, n_mice=m, arena_size=1.5, obs="local",
                               k_neighbours=K, catch_radius=0.15)
        state, ts = jax.jit(env.reset)(jax.random.key(n))
        assert int(ts.info["neighbour_overflow"]) == 0
        vel = jax.random.uniform(jax.random.key(n + 1), state.qvel.shape, minval=-1, maxval=1)
        state = state.replace(qvel=vel, caught=state.caught.at[:2].set(True))
        out[(n, m)] = (env, state, ts.replace(obs=jax.jit(env._get_obs)(state)))
    return out


def test_local_observation_is_size_invariant_and_matches_the_card(v0_local):
    dims = {env.obs_dim for env, _, _ in v0_local.values()}
    assert dims == {4 + 10 * K}
    for env, state, ts in v0_local.values():
        assert env.observation_space.shape == (env.obs_dim,) and ts.obs.shape == (env.num_agents, env.obs_dim)
        np.testing.assert_allclose(ts.obs, _reference_local(env, state), rtol=1e-5, atol=1e-6)
        assert env.observation_space.contains(np.asarray(ts.obs[0]))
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


# ---------------------------------------------------------------------------- catmouse-swarm
SWARM = dict(n_cats=24, n_mice=12, max_steps=5, cell_capacity=8)


@pytest.fixture(scope="module")
def swarm_rollout():
    """8 greedy steps of a small swarm with the grid search and with the dense one."""
    out = {}
    for search in ("grid", "dense"):
        env = swarm_bench.make("catmouse-swarm", neighbour_search=search, **SWARM)

        def run(key, env=env):
            state, ts0 = env.reset(key)

            def body(s, k):
                s2, ts = env.step(s, env.greedy_actions(s, k))
                return s2, (s, ts)
            _, (states, tss) = jax.lax.scan(body, state, jax.random.split(key, 8))
            return ts0, states, tss
        out[search] = (env, jax.jit(run)(jax.random.key(7)))
    return out


def test_swarm_steps_past_the_time_limit_hold_the_episode_and_pay_nothing(swarm_rollout):
    # The fixture's 8 steps run past max_steps=5: steps 6..8 start from the ended state.
    env, (_, states, tss) = swarm_rollout["grid"]
    reward, trunc = np.asarray(tss.reward), np.asarray(tss.truncated)
    assert trunc[4] and np.all(reward[:5] != 0)             # the step cost is paid up to the end
    assert np.all(trunc[5:]) and not np.any(np.asarray(tss.terminated)[5:])
    assert np.all(reward[5:] == 0) and np.all(np.asarray(tss.info["reward/step_cost"])[5:] == 0)
    np.testing.assert_array_equal(np.asarray(states.t)[5:], SWARM["max_steps"])  # held, t stops
    np.testing.assert_array_equal(np.asarray(states.qpos)[5], np.asarray(states.qpos)[7])


def test_swarm_sizes_arena_and_limits():
    env = swarm_bench.make("catmouse-swarm")
    assert env.task_id == "catmouse-swarm-v0" and (env.num_agents, env.n_mice) == (256, 128)
    assert env.cfg.arena_size == pytest.approx(32.0) and env.obs_dim == 4 + 10 * 4
    big = swarm_bench.make("catmouse-swarm", n_cats=1024, n_mice=512)
    assert big.cfg.arena_size == pytest.approx(64.0) and big.obs_dim == env.obs_dim
    assert big.mjx_model is None                       # no MuJoCo model is built for swarms
    top = swarm_bench.make("catmouse-swarm", n_cats=4096, n_mice=2048)
    assert top.cfg.arena_size == pytest.approx(128.0)
    with pytest.raises(ValueError, match="n_cats"):
        swarm_bench.make("catmouse-swarm", n_cats=4097)
    fixed = swarm_bench.make("catmouse-swarm", n_cats=16, n_mice=8, arena_size=5.0)
    assert fixed.cfg.arena_size == 5.0


def test_swarm_physics_is_v0s_mjx_step():
    kw = dict(n_cats=3, n_mice=2, arena_size=2.0, substeps=2)
    v0 = swarm_bench.make("catmouse-continuous-v0", **kw)
    sw = swarm_bench.make("catmouse-swarm", **kw)
    key = jax.random.split(jax.random.key(0), 3)
    qpos = jax.random.uniform(key[0], (10,), minval=0.05, maxval=1.95)
    qvel = jax.random.uniform(key[1], (10,), minval=-1.5, maxval=1.5)
    ctrl = jax.random.uniform(key[2], (6,), minval=-1, maxval=1)
    for got, want in zip(jax.jit(sw._physics)(qpos, qvel, ctrl), jax.jit(v0._physics)(qpos, qvel, ctrl),
                         strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


def test_swarm_grid_and_dense_searches_give_the_same_episode(swarm_rollout):
    (_, grid), (_, dense) = swarm_rollout["grid"], swarm_rollout["dense"]
    def plain(tree):   # PRNG keys as their integer data, so every leaf compares
        return jax.tree.leaves(jax.tree.map(
            lambda x: jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x, tree))
    for a, b in zip(plain(grid), plain(dense), strict=True):
        np.testing.assert_array_equal(a, b)
    ts = grid[2]
    assert int(ts.info["neighbour_overflow"].max()) == 0 and int(ts.info["comm_overflow"].max()) == 0
    assert bool(ts.truncated[4]) and int(ts.info["n_caught"].max()) >= 0


def test_swarm_rules_equal_the_dense_rules(swarm_rollout):
    env, (ts0, states, tss) = swarm_rollout["grid"]
    n, c = env.num_agents, env.cfg
    p0 = np.asarray(states.qpos[0]).reshape(-1, 2)
    d0 = np.hypot(*(p0[:n, None, :] - p0[None, n:, :]).transpose(2, 0, 1))
    assert d0.min() > 2 * c.catch_radius            # spawn rule (room enough in this arena)
    adj0 = communication_graph(jnp.asarray(p0[:n]), c.comm_radius, "euclidean")
    np.testing.assert_array_equal(comm_adjacency(ts0.info), adj0)
    for t in range(7):      # the scan stores the state before each step and the step's timestep
        before, after = (jax.tree.map(lambda x, i=i: x[i], states) for i in (t, t + 1))
        ts = jax.tree.map(lambda x, t=t: x[t], tss)
        p = np.asarray(after.qpos).reshape(-1, 2)
        d = np.hypot(*(p[:n, None, :] - p[None, n:, :]).transpose(2, 0, 1))
        close = (d <= c.catch_radius) & ~np.asarray(before.caught)[None]
        np.testing.assert_allclose(ts.info["reward/catch"], c.catch_reward * close.sum(1))
        np.testing.assert_array_equal(after.caught, np.asarray(before.caught) | close.any(0))
        adj = communication_graph(jnp.asarray(p[:n]), c.comm_radius, "euclidean")
        np.testing.assert_array_equal(comm_adjacency(ts.info), adj)
        np.testing.assert_array_equal(ts.info["components"], connected_components(adj))
        assert int(adj.sum()) > 0                    # some cats do talk


def test_swarm_auto_reset_batches_with_the_neighbour_table():
    env = Batched(AutoReset(swarm_bench.make("catmouse-swarm", n_cats=8, n_mice=4, max_steps=2)), 2)
    state, ts = jax.jit(env.reset)(jax.random.key(0))
    step = jax.jit(env.step)
    for _ in range(3):
        state, ts = step(state, jnp.zeros((2, 8, 2)))
    assert "comm" not in ts.info and ts.info["comm_neighbours"].shape == (2, 8, 16)
    assert ts.obs.shape == (2, 8, 44) and bool(jnp.all(ts.info["episode_length"] >= 1))
