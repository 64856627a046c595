"""Rules of discrete Cat & Mouse pinned on hand-built states."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.envs.grid.catmouse import CatMouseGridState

STAY, UP_LEFT, UP, UP_RIGHT, LEFT, RIGHT, DOWN_LEFT, DOWN, DOWN_RIGHT = range(9)


def make_state(cats, mice, caught=None, t=0, seed=0):
    mice = jnp.asarray(mice, jnp.int32)
    return CatMouseGridState(
        key=jax.random.key(seed), t=jnp.int32(t),
        cat_pos=jnp.asarray(cats, jnp.int32), mouse_pos=mice,
        caught=jnp.zeros(len(mice), bool) if caught is None else jnp.asarray(caught),
    )


def mice_after(env, state, seeds, cat_actions):
    step = jax.jit(env.step)
    out = []
    for s in seeds:
        new, _ = step(state.replace(key=jax.random.key(s)), jnp.asarray(cat_actions, jnp.int32))
        out.append(tuple(map(tuple, np.asarray(new.mouse_pos))))
    return out


def test_mouse_flees_directly_away_from_seen_cat():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=5)
    state = make_state([[2, 3]], [[2, 2]])  # cat right of the mouse
    assert set(mice_after(env, state, range(20), [STAY])) == {((2, 1),)}
    state = make_state([[3, 3]], [[2, 2]])  # cat down-right: flee up-left
    assert set(mice_after(env, state, range(20), [STAY])) == {((1, 1),)}


def test_mouse_ignores_unseen_cat_and_wanders():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=6)
    state = make_state([[5, 5]], [[1, 1]])  # cat 4 cells away, mouse radius 1
    outcomes = set(mice_after(env, state, range(120), [STAY]))
    # A wandering mouse inside the grid reaches all 9 cells of its neighbourhood,
    # including cells closer to the cat.
    assert len(outcomes) == 9
    assert ((2, 2),) in outcomes


def test_blocked_mouse_picks_only_distance_increasing_moves():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=4)
    # Cat straight below a mouse on the top edge: "directly away" leaves the grid, so the
    # mouse must choose among on-grid king moves that increase Manhattan distance:
    # exactly the two sideways moves along the edge.
    state = make_state([[1, 1]], [[0, 1]])
    outcomes = set(mice_after(env, state, range(60), [STAY]))
    assert outcomes == {((0, 0),), ((0, 2),)}


def test_cornered_mouse_with_no_escape_stays():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=4)
    state = make_state([[1, 1]], [[0, 0]])
    assert set(mice_after(env, state, range(20), [DOWN_RIGHT])) == {((0, 0),)}


def test_two_mice_on_one_cell_can_split():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=2, grid_size=6)
    state = make_state([[5, 5]], [[1, 1], [1, 1]])
    outcomes = mice_after(env, state, range(30), [STAY])
    assert any(a != b for a, b in outcomes)


def test_catch_pays_exactly_the_cats_on_the_cell():
    env = swarm_bench.make("catmouse-grid", n_cats=3, n_mice=2, grid_size=5, mouse_radius=0)
    # mouse_radius 0: mice only flee from cats on their own cell; both mice sit on a
    # cell next to cats 0 and 1, which step onto it; cat 2 is elsewhere.
    state = make_state([[1, 1], [1, 3], [4, 4]], [[0, 2], [0, 2]])
    # Mice wander first; search for a key where both mice stay at (0, 2).
    step = jax.jit(env.step)
    for seed in range(200):
        s = state.replace(key=jax.random.key(seed))
        new, ts = step(s, jnp.array([UP_RIGHT, UP_LEFT, STAY], jnp.int32))
        if np.all(np.asarray(new.mouse_pos) == [0, 2]):
            break
    else:
        pytest.fail("no key left both mice in place")
    np.testing.assert_array_equal(ts.reward, [-1 + 20, -1 + 20, -1])
    assert bool(ts.terminated) and not bool(ts.truncated)
    assert int(ts.info["n_caught"]) == 2


def test_caught_mice_stay_caught_and_vanish_from_views():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=2, grid_size=4)
    state = make_state([[0, 0]], [[0, 1], [3, 3]], caught=[True, False])
    new, ts = env.step(state, jnp.array([STAY], jnp.int32))
    assert bool(new.caught[0])
    np.testing.assert_array_equal(new.mouse_pos[0], [0, 1])  # a caught mouse is frozen
    w = env._window
    mouse_window = np.asarray(ts.obs[0, w:2 * w])
    assert mouse_window.sum() == 0  # the caught neighbour is not observed
    # Moving onto a caught mouse pays nothing.
    new, ts = env.step(state, jnp.array([RIGHT], jnp.int32))
    np.testing.assert_array_equal(ts.reward, [-1.0])


def test_observation_layout_and_zero_padding():
    env = swarm_bench.make("catmouse-grid", n_cats=2, n_mice=2, grid_size=4)
    state = make_state([[0, 0], [0, 1]], [[1, 1], [3, 3]])
    obs = np.asarray(env._get_obs(state))
    cats0 = obs[0, :9].reshape(3, 3)
    mice0 = obs[0, 9:18].reshape(3, 3)
    np.testing.assert_array_equal(cats0, [[0, 0, 0], [0, 1, 1], [0, 0, 0]])
    np.testing.assert_array_equal(mice0, [[0, 0, 0], [0, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(obs[1, 18:20], [0, 1 / 3])  # own (row, col) / (G - 1)
    np.testing.assert_array_equal(obs[:, 20:22], np.eye(2))  # id one-hot
    assert obs.shape == (2,) + env.observation_space.shape


def test_truncation_is_not_termination():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=6, max_steps=2)
    state = make_state([[5, 5]], [[0, 0]])
    state, ts = env.step(state, jnp.array([STAY], jnp.int32))
    assert not bool(ts.truncated) and not bool(ts.terminated)
    state, ts = env.step(state, jnp.array([STAY], jnp.int32))
    assert bool(ts.truncated) and not bool(ts.terminated)
    np.testing.assert_array_equal(ts.reward, [-1.0])


def test_same_key_same_trajectory_and_jit_vmap():
    env = swarm_bench.make("catmouse-grid")

    def rollout(key):
        state, ts = env.reset(key)

        def body(s, k):
            s, ts = env.step(s, env.greedy_actions(s, k))
            return s, (ts.obs, ts.reward)

        return jax.lax.scan(body, state, jax.random.split(key, 30))[1]

    f = jax.jit(jax.vmap(rollout))
    keys = jax.random.split(jax.random.key(3), 8)
    a, b = f(keys), f(keys)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0][0], a[0][1])  # different keys, different episodes


def test_reset_places_entities_on_distinct_cells():
    env = swarm_bench.make("catmouse-grid", n_cats=4, n_mice=12, grid_size=4)
    states, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(0), 50))
    cells = np.concatenate([states.cat_pos, states.mouse_pos], axis=1)
    flat = cells[..., 0] * 4 + cells[..., 1]
    assert all(len(set(row)) == 16 for row in flat)


def test_first_slot_of_reset_is_uniform_over_cells():
    # Floyd's algorithm alone would bias early slots (cats) to low cell indices.
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=6, grid_size=4)
    states, _ = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.key(1), 8000))
    flat = np.asarray(states.cat_pos[:, 0, 0] * 4 + states.cat_pos[:, 0, 1])
    counts = np.bincount(flat, minlength=16)
    assert counts.min() > 0.8 * 500 and counts.max() < 1.2 * 500


def test_bad_actions_are_rejected_with_a_clear_message():
    env = swarm_bench.make("catmouse-grid")
    state, _ = env.reset(jax.random.key(0))
    with pytest.raises(ValueError, match=r"shape \(3,\), expected \(2,\)"):
        env.step(state, jnp.zeros(3, jnp.int32))
    with pytest.raises(ValueError, match="must be integers"):
        env.step(state, jnp.zeros(2, jnp.float32))


def test_greedy_chases_seen_mouse():
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=5)
    state = make_state([[2, 2]], [[1, 3]])
    np.testing.assert_array_equal(env.greedy_actions(state, jax.random.key(0)), [UP_RIGHT])


def test_info_carries_locality():
    env = swarm_bench.make("catmouse-grid", n_cats=3, n_mice=1, grid_size=6, comm_radius=1)
    state = make_state([[0, 0], [1, 1], [5, 5]], [[3, 3]])
    _, ts = env.step(state, jnp.array([STAY] * 3, jnp.int32))
    np.testing.assert_array_equal(ts.info["components"], [0, 0, 2])
    assert ts.info["comm"].shape == (3, 3) and ts.info["comm"].dtype == bool
