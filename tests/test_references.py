"""The scripted greedy references: exact mouse law, and greedy beats random where it normalises."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.benchmarks.references import compare, settings
from swarm_bench.envs.grid.catmouse import CatMouseGridState
from swarm_bench.envs.grid.common import KING_MOVES
from swarm_bench.envs.grid.reference import mouse_next_cell_probs


def _state(cats, mice, caught=None):
    mice = jnp.asarray(mice, jnp.int32)
    return CatMouseGridState(key=jax.random.key(0), t=jnp.int32(0), cat_pos=jnp.asarray(cats, jnp.int32),
                             mouse_pos=mice,
                             caught=jnp.zeros(len(mice), bool) if caught is None else jnp.asarray(caught))


@pytest.mark.parametrize("rules", ["swarm", "paper-code"])
def test_mouse_law_matches_the_env_rule(rules):
    """mouse_next_cell_probs equals the frequencies of the env's own mouse move (4000 draws)."""
    env = swarm_bench.make("catmouse-grid", n_cats=3, n_mice=6, grid_size=4, rules=rules)
    # A corner mouse facing a diagonal cat (cornered: stays), an edge mouse fleeing
    # along the wall, one fleeing two cats on one cell into the wall, one wandering in a
    # corner (off-grid moves stay), one seeing three cats on two cells (swarm: 1/3 vs 2/3,
    # paper-code: one option per cell, 1/2 each), one caught.
    cats = [[1, 1], [2, 3], [2, 3]]
    mice = [[0, 0], [0, 2], [3, 3], [3, 0], [1, 2], [2, 2]]
    state = _state(cats, mice, caught=[False] * 5 + [True])
    p = np.asarray(mouse_next_cell_probs(env.cfg, state.cat_pos, state.mouse_pos, state.caught))
    np.testing.assert_allclose(p[:5].sum(1), 1.0, atol=1e-6)
    assert np.all(p[5] == 0)
    draws = 4000
    move = jax.jit(jax.vmap(lambda k: env._move_mice(k, state)))
    new = np.asarray(move(jax.random.split(jax.random.key(1), draws)))            # [draws, m, 2]
    offs = new - np.asarray(mice)[None]
    idx = np.argmax(np.all(offs[:, :, None, :] == KING_MOVES[None, None], -1), -1)  # [draws, m]
    freq = np.stack([np.bincount(idx[:, j], minlength=9) / draws for j in range(5)])
    np.testing.assert_allclose(freq, p[:5], atol=0.03)
    assert p[0, 0] == 1.0  # cornered by the diagonal cat: the closed form says it stays
    np.testing.assert_allclose(p[3, 0], 6 / 9, atol=1e-6)  # corner wander: 5 off-grid moves stay
    right, up_left = 5, 1  # (1,2) flees (1,1) to (1,3), and (2,3) to (0,1)
    want = (1 / 3, 2 / 3) if rules == "swarm" else (1 / 2, 1 / 2)
    np.testing.assert_allclose(p[4, [right, up_left]], want, atol=1e-6)


def test_intercept_steps_onto_the_cornered_mouses_escape():
    """Mouse (0,0), cat (0,1): the only escape raising the distance is (1,0); the cat goes there."""
    env = swarm_bench.make("catmouse-grid", n_cats=1, n_mice=1, grid_size=5)
    state = _state([[0, 1]], [[0, 0]])
    a = int(env.greedy_actions(state, jax.random.key(0))[0])
    assert tuple(KING_MOVES[a]) == (1, -1)
    _, ts = env.step(state, jnp.array([a], jnp.int32))
    assert bool(ts.terminated) and float(ts.reward[0]) == 9.0  # caught: +10 - 1


def test_two_cats_do_not_cover_the_same_cell():
    """Edge mouse (0,1) fleeing cat (1,1) goes to (0,0) or (0,2): two cats take one each."""
    env = swarm_bench.make("catmouse-grid", n_cats=2, n_mice=1, grid_size=5, mouse_radius=1)
    state = _state([[1, 1], [1, 1]], [[0, 1]])
    for seed in range(5):
        a = np.asarray(env.greedy_actions(state, jax.random.key(seed)))
        dest = {tuple(np.array([1, 1]) + KING_MOVES[i]) for i in a}
        assert dest == {(0, 0), (0, 2)}


_GRID = settings(grid_only=True)


@pytest.mark.parametrize("task,overrides", _GRID,
                         ids=[f"{t}-{'-'.join(f'{k}{v}' for k, v in sorted(o.items())) or 'default'}"
                              for t, o in _GRID])
def test_greedy_beats_random_on_every_grid_setting(task, overrides):
    """Every grid task default and every task setting of experiments/paper.toml (both rule sets)."""
    row = compare(task, overrides, episodes=8)
    assert row["greedy_beats_random"], row


def test_settings_cover_defaults_and_the_papers_grid():
    tasks = settings()
    assert ("catmouse-continuous-v0", {}) in tasks and ("catmouse-swarm-v0", {}) in tasks
    paper = [(t, o) for t, o in tasks if o]
    # 2 tasks x 2 rule sets x (agents 2/3/4 at grid 4, grids 6 and 8, grid 5): 24 settings,
    # of which the swarm-rules 2-agent grid-4 one is each task's default (counted once).
    assert len(paper) == 22 and len(_GRID) == 24
    assert ("catmouse-grid-v0", {"grid_size": 8, "n_cats": 2, "n_mice": 14, "max_steps": 50,
                                 "rules": "paper-code"}) in paper
