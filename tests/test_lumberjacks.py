"""Rules of lumberjacks-grid-v0 on hand-built states (see docs/tasks/lumberjacks-grid.md)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.core.locality import connected_components_propagation
from swarm_bench.envs.grid import common
from swarm_bench.envs.grid.common import floyd_distinct_cells, window_hits
from swarm_bench.envs.grid.lumberjacks import LumberjacksState

NOOP, DOWN, LEFT, UP, RIGHT = range(5)


class Jitted:
    """The env with jitted entry points: eager op-by-op dispatch is slow on CPU CI."""

    def __init__(self, env):
        self.env = env
        self.step = jax.jit(env.step)
        self.reset = jax.jit(env.reset)
        self.observe = jax.jit(env._observe)
        self.global_state = jax.jit(env.global_state)
        self.greedy_actions = jax.jit(env.greedy_actions)

    def __getattr__(self, name):
        return getattr(self.env, name)


def make(**kw):
    return Jitted(swarm_bench.make("lumberjacks-grid-v0", **kw))


def state_of(agents, trees, strength, cut=None, t=0):
    trees = np.asarray(trees, np.int32).reshape(-1, 2)
    return LumberjacksState(
        key=jax.random.key(0), t=jnp.int32(t), agent_pos=jnp.asarray(agents, jnp.int32),
        tree_pos=jnp.asarray(trees), tree_strength=jnp.asarray(strength, jnp.int32),
        tree_cut=jnp.zeros(len(trees), bool) if cut is None else jnp.asarray(cut))


def act(*a):
    return jnp.asarray(a, jnp.int32)


def test_defaults_and_shapes():
    env = make()
    assert (env.num_agents, env.n_trees, env.grid_size, env.obs_radius, env.comm_radius) == (2, 6, 4, 1, 1)
    assert env.cfg.max_steps == 100 and env.metric == "chebyshev" and env.world_size == 4
    assert env.action_space.n == 5
    assert env.observation_space.shape == (2 + 3 + 2 * 9,)
    big = make(n_agents=3, obs_radius=2, grid_size=6, n_trees=10)
    assert big.observation_space.shape == (3 + 3 + 2 * 25,)
    assert big.global_state_size == 2 * 36 + 3 * 36 + 1
    state, ts = big.reset(jax.random.key(1))
    assert ts.obs.shape == (3, 56) and ts.obs.dtype == jnp.float32
    assert big.global_state(state).shape == (big.global_state_size,)
    assert set(ts.info) >= {"comm", "components", "trees_cut", "trees_left"}
    assert int(ts.info["trees_left"]) == 10


def test_reset_distribution():
    env = make(grid_size=4, n_agents=3, n_trees=16)  # every cell holds a tree
    states, _ = jax.jit(jax.vmap(env.env.reset))(jax.random.split(jax.random.key(2), 300))
    flat = np.asarray(states.tree_pos[..., 0] * 4 + states.tree_pos[..., 1])
    assert all(len(set(row)) == 16 for row in flat)
    s = np.asarray(states.tree_strength)
    assert s.min() == 1 and s.max() == 3
    p = np.asarray(states.agent_pos)
    assert p.min() == 0 and p.max() == 3


def test_floyd_cells_distinct_and_uniform():
    # 3 of the 9 cells of a 3x3 grid: all 84 subsets appear, with about equal frequency.
    u = jax.random.bits(jax.random.key(3), (20000, 3), jnp.uint32)
    cells = jax.jit(jax.vmap(lambda x: floyd_distinct_cells(x, 3, 3)))(u)
    flat = np.sort(np.asarray(cells[..., 0] * 3 + cells[..., 1]), axis=1)
    assert np.all(np.diff(flat, axis=1) > 0)
    _, counts = np.unique(flat, axis=0, return_counts=True)
    assert len(counts) == 84
    expect = 20000 / 84
    assert counts.min() > 0.6 * expect and counts.max() < 1.4 * expect


def test_window_hits_and_counts_match_brute_force():
    key = jax.random.key(4)
    c = jax.random.randint(key, (5, 2), 0, 6)
    e = jax.random.randint(jax.random.fold_in(key, 1), (7, 2), 0, 6)
    w = jax.random.uniform(jax.random.fold_in(key, 2), (7,))
    cn, en, wn = np.asarray(c), np.asarray(e), np.asarray(w)
    for r in (0, 1, 2):
        offsets = common.window_offsets(r)
        ref = np.zeros((5, len(offsets)))
        for i in range(5):
            for k, off in enumerate(offsets):
                for j in range(7):
                    if np.array_equal(cn[i] + off, en[j]):
                        ref[i, k] += wn[j]
        hits = jax.jit(window_hits, static_argnums=2)(c, e, r)
        np.testing.assert_allclose(jnp.sum(jnp.where(hits, w[None, :, None], 0.0), axis=1), ref, rtol=1e-6)
        counts = jax.jit(common.window_counts, static_argnums=3)(c, e, w, r)
        np.testing.assert_allclose(counts, ref, rtol=1e-6)


def test_tree_needs_enough_agents_and_only_cutters_are_paid():
    env = make(n_agents=3, n_trees=1, grid_size=4)
    # Strength 2 tree at (1, 1); agent 0 already on it, agent 1 next to it, agent 2 far away.
    s = state_of([[1, 1], [1, 2], [3, 3]], [[1, 1]], [2])
    s1, ts = env.step(s, act(NOOP, UP, NOOP))  # agent 1 walks away: only one agent on the tree
    assert not bool(s1.tree_cut[0]) and int(ts.info["trees_cut"]) == 0
    np.testing.assert_allclose(ts.reward, [-1.0, -1.0, -1.0])
    assert not bool(ts.terminated)
    s2, ts = env.step(s, act(NOOP, LEFT, NOOP))  # agent 1 joins: two agents >= strength 2
    assert bool(s2.tree_cut[0]) and int(ts.info["trees_cut"]) == 1 and int(ts.info["trees_left"]) == 0
    np.testing.assert_allclose(ts.reward, [9.0, 9.0, -1.0])  # 10 to each cutter, bystander not paid
    assert bool(ts.terminated) and not bool(ts.truncated)
    # A cut tree pays nothing again and does not show in observations. (Checked while the
    # episode goes on, a second tree still standing out of every window: stepping an ended
    # episode pays nothing at all, by the stepping-past-the-end rule of docs/usage.md.)
    env2 = make(n_agents=3, n_trees=2, grid_size=4)
    s = state_of([[1, 1], [1, 1], [3, 3]], [[1, 1], [3, 0]], [2, 1])
    s = s.replace(tree_cut=jnp.array([True, False]))
    s3, ts = env2.step(s, act(NOOP, NOOP, NOOP))
    assert not bool(ts.terminated)
    np.testing.assert_allclose(ts.reward, [-1.0, -1.0, -1.0])
    assert float(jnp.sum(ts.obs[:, env2.obs_slices["trees"]])) == 0.0


def test_cut_after_all_moves_and_strength_one_single_agent():
    env = make(n_agents=2, n_trees=2)
    # Agent 0 steps onto a strength-1 tree; agent 1 leaves the other strength-1 tree it stood on.
    s = state_of([[0, 1], [2, 2]], [[0, 0], [2, 2]], [1, 1])
    s1, ts = env.step(s, act(LEFT, DOWN))
    np.testing.assert_array_equal(s1.tree_cut, [True, False])
    np.testing.assert_allclose(ts.reward, [9.0, -1.0])
    # Strength 2 with both agents arriving in the same step is cut.
    s = state_of([[0, 1], [1, 0]], [[0, 0]], [2])
    s1, ts = env.step(s, act(LEFT, UP))
    assert bool(s1.tree_cut[0])
    np.testing.assert_allclose(ts.reward, [9.0, 9.0])


def test_agents_reach_last_row_and_column_and_are_clipped():
    env = make(grid_size=4, n_agents=2, n_trees=1)
    s = state_of([[2, 2], [0, 0]], [[1, 1]], [2])
    s, _ = env.step(s, act(DOWN, UP))
    np.testing.assert_array_equal(s.agent_pos, [[3, 2], [0, 0]])
    s, _ = env.step(s, act(RIGHT, LEFT))
    np.testing.assert_array_equal(s.agent_pos, [[3, 3], [0, 0]])
    s, _ = env.step(s, act(DOWN, NOOP))
    s, _ = env.step(s, act(RIGHT, NOOP))
    np.testing.assert_array_equal(s.agent_pos, [[3, 3], [0, 0]])  # clipped at the corner
    s, _ = env.step(s, act(LEFT, DOWN))
    np.testing.assert_array_equal(s.agent_pos, [[3, 2], [1, 0]])


def test_observation_layout_and_zero_padding_at_edges():
    env = make(grid_size=4, n_agents=2, n_trees=2, max_steps=100)
    # Agent 0 in the top-left corner, agent 1 diagonal below-right of it; trees at (0, 1)
    # (strength 2) and (3, 3) (strength 1, out of both views).
    s = state_of([[0, 0], [1, 1]], [[0, 1], [3, 3]], [2, 1], t=7)
    obs = np.asarray(env.observe(s))
    sl = env.obs_slices
    np.testing.assert_array_equal(obs[:, sl["id"]], np.eye(2))
    np.testing.assert_allclose(obs[0, sl["pos"]], [0.0, 0.0])
    np.testing.assert_allclose(obs[1, sl["pos"]], [1 / 3, 1 / 3])
    np.testing.assert_allclose(obs[:, sl["time"]], [[0.07], [0.07]])
    a0 = obs[0, sl["agents"]].reshape(3, 3)
    t0 = obs[0, sl["trees"]].reshape(3, 3)
    # Row/col -1 are off-grid -> zeros; centre holds the agent itself (1/n), (1,1) agent 1.
    np.testing.assert_allclose(a0, [[0, 0, 0], [0, 0.5, 0], [0, 0, 0.5]])
    np.testing.assert_allclose(t0, [[0, 0, 0], [0, 0, 1.0], [0, 0, 0]])
    a1 = obs[1, sl["agents"]].reshape(3, 3)
    t1 = obs[1, sl["trees"]].reshape(3, 3)
    np.testing.assert_allclose(a1, [[0.5, 0, 0], [0, 0.5, 0], [0, 0, 0]])
    np.testing.assert_allclose(t1, [[0, 1.0, 0], [0, 0, 0], [0, 0, 0]])
    # Bottom-right corner agent: only the top-left 2x2 of its window is on the grid.
    s = state_of([[3, 3], [3, 3]], [[3, 3], [2, 2]], [2, 1])
    obs = np.asarray(env.observe(s))
    np.testing.assert_allclose(obs[0, sl["agents"]].reshape(3, 3), [[0, 0, 0], [0, 1.0, 0], [0, 0, 0]])
    np.testing.assert_allclose(obs[0, sl["trees"]].reshape(3, 3), [[0.5, 0, 0], [0, 1.0, 0], [0, 0, 0]])


def test_radius_zero_window_is_own_cell():
    env = make(obs_radius=0, n_trees=1)
    s = state_of([[2, 2], [2, 3]], [[2, 2]], [1])
    obs = np.asarray(env.observe(s))
    assert obs.shape == (2, 2 + 3 + 2)
    np.testing.assert_allclose(obs[:, -2:], [[0.5, 0.5], [0.5, 0.0]])


def test_global_state_layout():
    env = make(grid_size=3, n_agents=2, n_trees=2, max_steps=10)
    s = state_of([[0, 0], [0, 0]], [[2, 1], [1, 1]], [1, 2], cut=[False, True], t=4)
    gs = np.asarray(env.global_state(s))
    g2 = 9
    agents, trees, onehot, t = gs[:g2], gs[g2:2 * g2], gs[2 * g2:-1].reshape(2, g2), gs[-1]
    np.testing.assert_allclose(agents, np.eye(9)[0] * 1.0)  # two agents on cell 0, / n = 1
    np.testing.assert_allclose(trees, np.eye(9)[7] * 0.5)  # the cut tree at cell 4 is gone
    np.testing.assert_allclose(onehot, [np.eye(9)[0], np.eye(9)[0]])
    assert t == pytest.approx(0.4)


def test_step_cost_truncation_and_termination():
    env = make(n_trees=1, max_steps=3)
    s = state_of([[0, 0], [0, 0]], [[3, 3]], [2])
    dones = []
    for _ in range(3):
        s, ts = env.step(s, act(NOOP, NOOP))
        np.testing.assert_allclose(ts.reward, [-1.0, -1.0])
        dones.append((bool(ts.terminated), bool(ts.truncated)))
    assert dones == [(False, False), (False, False), (False, True)]
    # Cutting the last tree exactly at the time limit: terminated, not truncated.
    s = state_of([[3, 2], [2, 3]], [[3, 3]], [2], t=2)
    s, ts = env.step(s, act(RIGHT, DOWN))
    assert bool(ts.terminated) and not bool(ts.truncated)
    np.testing.assert_allclose(ts.reward, [9.0, 9.0])


def test_comm_info_and_locality_view():
    env = make(n_agents=3, n_trees=1, comm_radius=1)
    s = state_of([[0, 0], [1, 1], [3, 3]], [[2, 2]], [3])
    _, ts = env.step(s, act(NOOP, NOOP, NOOP))
    np.testing.assert_array_equal(ts.info["comm"], [[0, 1, 0], [1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(ts.info["components"], [0, 0, 2])
    np.testing.assert_array_equal(ts.info["components"], connected_components_propagation(ts.info["comm"]))
    _, ts = make(n_agents=3, n_trees=1, comm_radius=-1).step(s, act(NOOP, NOOP, NOOP))
    assert not bool(jnp.any(ts.info["comm"]))
    lv = env.locality_view(s.replace(tree_cut=jnp.array([True])))
    assert lv.agent_pos.dtype == jnp.float32 and lv.target_pos.shape == (1, 2)
    np.testing.assert_array_equal(lv.target_active, [False])
    np.testing.assert_allclose(lv.target_value, [3.0])


def test_greedy_policy():
    """The gathering reference: everyone walks to the uncut tree of least summed distance."""
    env = make(n_agents=3, n_trees=2, grid_size=6)
    # Tree 0 at (0,0) is 0 + 2 + 10 = 12 moves from the agents, tree 1 at (3,3) 6 + 4 + 4 = 14:
    # tree 0. Agent 0 stands on it (noop); agent 1 at (1,1) has equal offsets -> vertical
    # first: up; agent 2 at (5,5): up as well.
    s = state_of([[0, 0], [1, 1], [5, 5]], [[0, 0], [3, 3]], [3, 3])
    keys = jax.random.split(jax.random.key(5), 4)
    a = np.asarray(jax.jit(jax.vmap(lambda k: env.env.greedy_actions(s, k)))(keys))
    np.testing.assert_array_equal(a, np.tile([NOOP, UP, UP], (4, 1)))  # deterministic, key unused
    # Cut trees are ignored: with tree 0 cut everyone heads for (3,3).
    s = s.replace(tree_cut=jnp.array([True, False]))
    np.testing.assert_array_equal(env.greedy_actions(s, jax.random.key(0)), [DOWN, DOWN, UP])
    # Swarm rules pay only agents on the cell: one move away, an agent waits until every
    # agent is at most one move away, then all step on together.
    env = make(n_agents=2, n_trees=1, grid_size=6)
    s = state_of([[2, 2], [2, 5]], [[2, 3]], [1])
    np.testing.assert_array_equal(env.greedy_actions(s, jax.random.key(0)), [NOOP, LEFT])
    s = state_of([[2, 2], [2, 4]], [[2, 3]], [1])
    np.testing.assert_array_equal(env.greedy_actions(s, jax.random.key(0)), [RIGHT, LEFT])
    # Paper-code rules pay everyone for every cut: nobody waits.
    env = make(n_agents=2, n_trees=1, grid_size=6, rules="paper-code", max_steps=50)
    s = state_of([[2, 2], [2, 5]], [[2, 3]], [1])
    np.testing.assert_array_equal(env.greedy_actions(s, jax.random.key(0)), [RIGHT, LEFT])


def test_same_key_same_trajectory_and_jit_vmap():
    env = make().env

    def rollout(key):
        state, ts = env.reset(key)

        def body(c, k):
            state = c
            a = env.greedy_actions(state, k)
            state, ts = env.step(state, a)
            return state, (ts.obs, ts.reward)

        _, out = jax.lax.scan(body, state, jax.random.split(jax.random.fold_in(key, 1), 20))
        return out

    f = jax.jit(jax.vmap(rollout))
    keys = jax.random.split(jax.random.key(7), 4)
    a, b = f(keys), f(keys)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[0].shape == (4, 20, 2, env.observation_space.shape[0])
    assert not np.array_equal(a[0][0], a[0][1])  # different keys, different episodes
    # Unjitted single rollout equals the jitted batched one.
    np.testing.assert_array_equal(jax.jit(rollout)(keys[2])[1], a[1][2])


def test_bad_actions_raise():
    env = make()
    s, _ = env.reset(jax.random.key(0))
    env = env.env  # the eager step checks concrete action values
    with pytest.raises(ValueError, match="shape"):
        env.step(s, jnp.zeros((3,), jnp.int32))
    with pytest.raises(ValueError, match="integers"):
        env.step(s, jnp.zeros((2,), jnp.float32))
    with pytest.raises(ValueError, match="outside 0..4"):
        env.step(s, jnp.array([0, 5], jnp.int32))
    # Under jit out-of-range values are noops and counted.
    s = state_of([[1, 1], [2, 2]], [[0, 0]], [2])
    s1, ts = jax.jit(env.step)(s, jnp.array([7, -1], jnp.int32))
    np.testing.assert_array_equal(s1.agent_pos, s.agent_pos)
    assert int(ts.info["invalid_actions"]) == 2


@pytest.mark.parametrize("kw, key", [
    ({"n_trees": 17, "grid_size": 4}, "n_trees"),
    ({"grid_size": 1}, "grid_size"),
    ({"obs_radius": -1}, "obs_radius"),
    ({"comm_radius": -2}, "comm_radius"),
    ({"n_agents": 0}, "n_agents"),
    ({"max_steps": 0}, "max_steps"),
    ({"n_tree": 3}, "n_tree"),
])
def test_override_validation(kw, key):
    with pytest.raises(ValueError, match=key):
        make(**kw)


def test_registered():
    spec = swarm_bench.registry.resolve("lumberjacks-grid")
    assert spec.task_id == "lumberjacks-grid-v0" and spec.gym_id == "swarm_bench/LumberjacksGrid-v0"
    assert make(comm_radius=-1).comm_radius == -1
