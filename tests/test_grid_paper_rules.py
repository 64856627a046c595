"""``rules="paper-code"`` on the grid tasks: each rule of the paper's original code pinned on
hand-built states (docs/tasks/*.md, "Rule sets"); the default rules stay as they were."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_rollout_digests import rollout_digest

import swarm_bench
from swarm_bench.envs.grid.catmouse import CatMouseGridState
from swarm_bench.envs.grid.common import first_on_cell
from swarm_bench.envs.grid.lumberjacks import LumberjacksState

STAY, UP_LEFT = 0, 1
NOOP = 0


def cat_state(cats, mice, seed=0):
    mice = jnp.asarray(mice, jnp.int32)
    return CatMouseGridState(key=jax.random.key(seed), t=jnp.int32(0), cat_pos=jnp.asarray(cats, jnp.int32),
                             mouse_pos=mice, caught=jnp.zeros(len(mice), bool))


def mice_over_keys(env, state, n_keys, actions):
    """``[n_keys, n_mice, 2]`` mouse cells after one step from ``state`` under keys 0..n-1."""
    def one(k):
        return env.step(state.replace(key=k), jnp.asarray(actions, jnp.int32))[0].mouse_pos

    keys = jax.vmap(jax.random.key)(jnp.arange(n_keys))
    return np.asarray(jax.jit(jax.vmap(one))(keys))


def test_first_on_cell_marks_one_entity_per_occupied_cell():
    pos = jnp.asarray([[1, 1], [0, 2], [1, 1], [0, 2], [3, 3]], jnp.int32)
    np.testing.assert_array_equal(first_on_cell(pos), [True, True, False, False, True])


@pytest.mark.parametrize("rules,paid", [("swarm", 10.0), ("paper-code", 30.0)])
def test_catmouse_catch_is_paid_times_n_agents(rules, paid):
    # A cornered mouse at (0, 0) sees the cat at (1, 1), cannot increase its distance and
    # stays; that cat steps onto it. The other two cats are out of the mouse's sight.
    env = swarm_bench.make("catmouse-grid", n_cats=3, n_mice=1, grid_size=5, rules=rules)
    state = cat_state([[1, 1], [4, 4], [4, 3]], [[0, 0]])
    _, ts = jax.jit(env.step)(state, jnp.asarray([UP_LEFT, STAY, STAY], jnp.int32))
    np.testing.assert_array_equal(ts.reward, [-1.0 + paid, -1.0, -1.0])
    assert int(ts.info["n_caught"]) == 1 and bool(ts.terminated)


def test_catmouse_paper_code_moves_colocated_mice_together():
    # Three mice share a cell far from the only cat: they wander. The paper's code draws
    # one move per cell, so they always land together; ours draws per mouse.
    state = cat_state([[5, 5]], [[1, 1], [1, 1], [1, 1]])
    paper = mice_over_keys(swarm_bench.make("catmouse-grid", n_cats=1, n_mice=3, grid_size=6,
                                            rules="paper-code"), state, 200, [STAY])
    assert np.all(paper == paper[:, :1])  # every key: all mice on one cell
    assert len({tuple(c) for c in paper[:, 0]}) == 9  # still a random wander over 9 cells
    swarm = mice_over_keys(swarm_bench.make("catmouse-grid", n_cats=1, n_mice=3, grid_size=6),
                           state, 200, [STAY])
    assert np.mean(np.all(swarm == swarm[:, :1], axis=(1, 2))) < 0.3


def test_catmouse_paper_code_flees_from_a_cat_cell_not_a_cat():
    # Mouse at (2, 2) sees two cats on (1, 1) (flee to (3, 3)) and one cat on (3, 1) (flee to
    # (1, 3)). Per cat, the crowded cell is picked 2/3 of the time; per cell, 1/2.
    state = cat_state([[1, 1], [1, 1], [3, 1]], [[2, 2]])
    frac = {}
    for rules in ("swarm", "paper-code"):
        env = swarm_bench.make("catmouse-grid", n_cats=3, n_mice=1, grid_size=5, rules=rules)
        cells = mice_over_keys(env, state, 1000, [STAY] * 3)[:, 0]
        assert {tuple(c) for c in cells} == {(3, 3), (1, 3)}
        frac[rules] = np.mean(np.all(cells == [3, 3], axis=-1))
    # 1000 draws: standard error ~0.016, so these bands are > 5 sigma from the other rule.
    assert abs(frac["paper-code"] - 0.5) < 0.06
    assert abs(frac["swarm"] - 2 / 3) < 0.06


def jack_state(agents, trees, strength):
    trees = np.asarray(trees, np.int32).reshape(-1, 2)
    return LumberjacksState(key=jax.random.key(0), t=jnp.int32(0), agent_pos=jnp.asarray(agents, jnp.int32),
                            tree_pos=jnp.asarray(trees), tree_strength=jnp.asarray(strength, jnp.int32),
                            tree_cut=jnp.zeros(len(trees), bool))


@pytest.mark.parametrize("rules,rewards", [("swarm", [9.0, 9.0, -1.0]), ("paper-code", [19.0, 19.0, 19.0])])
def test_lumberjacks_paper_code_pays_every_agent_for_every_cut(rules, rewards):
    # Agents 0 and 1 each stand on a strength-1 tree; agent 2 stands on nothing. Two cuts.
    env = swarm_bench.make("lumberjacks-grid", n_agents=3, n_trees=3, max_steps=50, rules=rules)
    state = jack_state([[0, 0], [2, 2], [3, 0]], [[0, 0], [2, 2], [1, 3]], [1, 1, 3])
    _, ts = jax.jit(env.step)(state, jnp.asarray([NOOP] * 3, jnp.int32))
    np.testing.assert_array_equal(ts.reward, rewards)
    assert int(ts.info["trees_cut"]) == 2


def test_lumberjacks_paper_code_never_starts_an_agent_on_a_tree():
    keys = jax.random.split(jax.random.key(0), 400)
    for rules, on_tree_ever in (("paper-code", False), ("swarm", True)):
        env = swarm_bench.make("lumberjacks-grid", grid_size=4, n_trees=10, max_steps=50, rules=rules)
        s, _ = jax.jit(jax.vmap(env.reset))(keys)
        on = np.all(np.asarray(s.agent_pos)[:, :, None, :] == np.asarray(s.tree_pos)[:, None, :, :], axis=-1)
        assert bool(on.any()) is on_tree_ever
    # The agents' cells are spread over the free cells, not stuck on one: with 15 trees on 16
    # cells every agent must start on the single free cell.
    env = swarm_bench.make("lumberjacks-grid", grid_size=4, n_trees=15, max_steps=50, rules="paper-code")
    s, _ = jax.jit(jax.vmap(env.reset))(keys)
    flat_free = 120 - np.sum(np.asarray(s.tree_pos)[..., 0] * 4 + np.asarray(s.tree_pos)[..., 1], axis=1)
    np.testing.assert_array_equal(np.asarray(s.agent_pos)[..., 0] * 4 + np.asarray(s.agent_pos)[..., 1],
                                  np.stack([flat_free, flat_free], axis=1))
    env = swarm_bench.make("lumberjacks-grid", grid_size=4, n_trees=6, max_steps=50, rules="paper-code")
    s, _ = jax.jit(jax.vmap(env.reset))(keys)
    assert len({tuple(c) for c in np.asarray(s.agent_pos).reshape(-1, 2)}) == 16


def test_paper_code_caps_episodes_at_50_steps_with_a_clear_error():
    # The preset brings its own cap (issue 26): the task file's max_steps = 100 gives way to the
    # paper-code table's 50, the same task (config hash) as passing max_steps=50 by hand.
    env = swarm_bench.make("lumberjacks-grid", rules="paper-code")
    assert env.cfg.max_steps == 50
    by_hand = swarm_bench.make("lumberjacks-grid", rules="paper-code", max_steps=50)
    assert env.config_hash == by_hand.config_hash
    assert swarm_bench.make("lumberjacks-grid", rules="paper-code", max_steps=20).cfg.max_steps == 20
    assert swarm_bench.make("lumberjacks-grid").cfg.max_steps == 100  # the swarm rules keep theirs
    # An explicit conflicting max_steps still gets the clear error.
    with pytest.raises(ValueError, match=r"rules='paper-code' caps episodes at 50 steps.*max_steps=100; "
                                         r"pass max_steps=50"):
        swarm_bench.make("lumberjacks-grid", rules="paper-code", max_steps=100)
    with pytest.raises(ValueError, match="max_steps=60"):
        swarm_bench.make("catmouse-grid", rules="paper-code", max_steps=60)
    with pytest.raises(ValueError, match="n_trees=16 fills all 16 cells"):
        swarm_bench.make("lumberjacks-grid", rules="paper-code", max_steps=50, n_trees=16)
    with pytest.raises(ValueError, match=r"rules='paper' is not allowed.*'swarm', 'paper-code'"):
        swarm_bench.make("catmouse-grid", rules="paper")
    assert swarm_bench.make("lumberjacks-grid", rules="paper-code", max_steps=50).cfg.max_steps == 50


def test_default_rules_keep_their_config_hashes():
    # These hashes are pinned by the leaderboard's submissions (swarm-300k board): adding
    # the rules field must not move them; choosing paper-code must.
    assert swarm_bench.make("catmouse-grid").config_hash == "7bffe1dec29f"
    assert swarm_bench.make("lumberjacks-grid").config_hash == "4231475ce420"
    assert swarm_bench.make("catmouse-grid", rules="swarm").config_hash == "7bffe1dec29f"
    assert swarm_bench.make("catmouse-grid", rules="paper-code").config_hash != "7bffe1dec29f"


# The paper-code random streams are pinned like the default ones (jax 0.10.x CPU, 2026-12-16).
PAPER_PINNED = {
    "catmouse-grid-v0": "a3dfcb01e5eac29f",
    "lumberjacks-grid-v0": "76434239b44f3c40",
}


@pytest.mark.parametrize("task", list(PAPER_PINNED))
def test_paper_code_random_streams_are_pinned(task):
    assert rollout_digest(task, rules="paper-code", max_steps=50) == PAPER_PINNED[task]
