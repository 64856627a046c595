"""PettingZoo adapter: PettingZoo's own conformance tests and equality with the functional env.

Every registered task is covered (parametrised over ``swarm_bench.task_ids()``). Episodes
are shortened with a ``max_steps`` override so the checks see episode ends; one override
set per task keeps it to one compilation per task (adapters share compiled functions).
"""

from __future__ import annotations

import dataclasses
import warnings

import jax
import numpy as np
import pytest
from gymnasium.utils import seeding
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec
from space_bounds import UNBOUNDED

import swarm_bench
from swarm_bench.core.locality import comm_adjacency
from swarm_bench.gymnasium import draw_seeds
from swarm_bench.pettingzoo import SwarmParallelEnv, parallel_env
from swarm_bench.registry import resolve

TASKS = swarm_bench.task_ids()
SHORT = 4


def short(task_id: str) -> dict:
    """Overrides that cap episodes at SHORT steps (every task has ``max_steps``)."""
    names = {f.name for f in dataclasses.fields(resolve(task_id).env_class().default_config())}
    assert "max_steps" in names, f"{task_id} has no max_steps parameter"
    return {"max_steps": SHORT}


def make(task_id: str, **kw) -> SwarmParallelEnv:
    return parallel_env(task_id, **short(task_id), **kw)


def sample_actions(env: SwarmParallelEnv) -> dict:
    return {a: env.action_space(a).sample() for a in env.agents}


def test_tasks_are_registered():
    assert {"catmouse-grid-v0"} <= set(TASKS)


@pytest.mark.parametrize("task_id", TASKS)
def test_pettingzoo_conformance(task_id):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(make(task_id), num_cycles=3 * SHORT)
        api_test(parallel_to_aec(make(task_id)), num_cycles=3 * SHORT)
        parallel_seed_test(lambda: make(task_id), num_cycles=3 * SHORT)
    messages = [str(w.message) for w in caught]
    if task_id in UNBOUNDED:  # its only warnings: the infinite bounds it declares
        assert messages and all("infinity" in m for m in messages), messages
    else:  # real bounds: nothing for the checkers to flag
        assert messages == []
        env = make(task_id)
        assert env.state_space == env.env.global_state_space  # the task's declared bounds


@pytest.mark.parametrize("task_id", TASKS)
def test_matches_functional_env(task_id):
    """Same seed and actions -> the adapter returns the functional env's arrays."""
    env = make(task_id)
    fenv = env.env
    names = env.possible_agents
    assert names == [f"agent_{i}" for i in range(fenv.num_agents)]
    obs, infos = env.reset(seed=123)

    seeds = draw_seeds(seeding.np_random(123)[0])
    key = jax.random.fold_in(jax.random.key(seeds[0]), seeds[1])
    f_reset, f_step, f_global = jax.jit(fenv.reset), jax.jit(fenv.step), jax.jit(fenv.global_state)
    state, ts = f_reset(key)
    rng = np.random.default_rng(0)
    for t in range(SHORT):
        comm = np.asarray(comm_adjacency(ts.info))   # [n, n], also from a swarm's neighbour table
        for i, a in enumerate(names):
            np.testing.assert_array_equal(obs[a], np.asarray(ts.obs[i]))
            assert obs[a].dtype == np.float32
            assert infos[a]["comm_partners"] == [names[j] for j in range(len(names)) if comm[i, j]]
            assert a not in infos[a]["comm_partners"]
            assert infos[a]["component"] == int(ts.info["components"][i])
        np.testing.assert_array_equal(env.state(), np.asarray(f_global(state)))
        assert env.state().shape == env.state_space.shape
        if fenv.discrete_actions:
            joint = rng.integers(0, fenv.action_space.n, size=fenv.action_shape).astype(np.int32)
        else:
            joint = rng.uniform(-1, 1, size=fenv.action_shape).astype(np.float32)
        obs, rew, term, trunc, infos = env.step({a: joint[i] for i, a in enumerate(names)})
        state, ts = f_step(state, joint)
        for i, a in enumerate(names):
            assert rew[a] == pytest.approx(float(ts.reward[i]))
            assert term[a] is bool(ts.terminated) and trunc[a] is bool(ts.truncated)
        if bool(ts.terminated) or bool(ts.truncated):
            assert env.agents == []
            assert t == SHORT - 1 or bool(ts.terminated)
            break
        assert env.agents == names
    else:
        pytest.fail("episode did not end at max_steps")


@pytest.mark.parametrize("task_id", TASKS)
def test_episode_end_and_reseed(task_id):
    env = make(task_id)
    first, _ = env.reset(seed=7)
    steps = 0
    while env.agents:
        _, _, term, trunc, _ = env.step(sample_actions(env))
        steps += 1
        assert steps <= SHORT
    assert all(term[a] or trunc[a] for a in env.possible_agents)
    with pytest.raises(ValueError, match="episode is over"):
        env.step({a: env.action_space(a).sample() for a in env.possible_agents})
    again, _ = env.reset(seed=7)
    for a in env.possible_agents:
        np.testing.assert_array_equal(first[a], again[a])
    other, _ = env.reset(seed=8)
    assert any(not np.array_equal(first[a], other[a]) for a in env.possible_agents)


@pytest.mark.parametrize("task_id", TASKS)
def test_bad_actions_name_agent_and_space(task_id):
    env = make(task_id)
    env.reset(seed=0)
    good = {a: env.action_space(a).sample() for a in env.agents}
    last = env.agents[-1]
    space = env.action_space(last)
    missing = dict(good)
    del missing[last]
    with pytest.raises(ValueError, match=f"no action for agent '{last}'"):
        env.step(missing)
    with pytest.raises(ValueError, match="unknown agent 'bob'"):
        env.step({**good, "bob": good[last]})
    with pytest.raises(ValueError, match=f"agent '{last}' has shape"):
        env.step({**good, last: np.stack([good[last]] * 2)})
    if env.env.discrete_actions:
        for bad in (space.n, -1):
            with pytest.raises(ValueError, match=rf"agent '{last}'.*out of range.*Discrete\({space.n}\)"):
                env.step({**good, last: bad})
        with pytest.raises(ValueError, match=f"agent '{last}'.*must be integers"):
            env.step({**good, last: 1.0})
    else:
        nan = np.full(space.shape, np.nan, np.float32)
        with pytest.raises(ValueError, match=f"agent '{last}'.*NaN"):
            env.step({**good, last: nan})
    with pytest.raises(ValueError, match="dict keyed by agent"):
        env.step([good[a] for a in env.agents])
    # The failed calls left the episode untouched: a good step still works.
    obs, *_ = env.step(good)
    assert set(obs) == set(env.possible_agents)


@pytest.mark.parametrize("task_id", TASKS)
def test_render_modes(task_id):
    env = make(task_id, render_mode="ansi")
    env.reset(seed=3)
    text = env.render()
    lines = text.splitlines()
    assert lines[0] == f"{env.task_id} t=0"
    view = jax.device_get(env.env.locality_view(env._state))
    if env.env.metric == "chebyshev":
        grid = [row.split(" ") for row in lines[1:-1]]
        side = int(env.env.world_size)
        assert len(grid) == side and all(len(r) == side for r in grid)
        cells = np.asarray(view.agent_pos).astype(int)
        targets = {tuple(p) for p, on in zip(np.asarray(view.target_pos).astype(int),
                                               np.asarray(view.target_active), strict=True) if on}
        for i, (r, c) in enumerate(cells):
            alone = sum(tuple(q) == (r, c) for q in cells) == 1
            if alone and (r, c) not in targets:
                assert grid[r][c] == str(i)
        n_target_cells = sum(ch in "*@" for row in grid for ch in row)
        assert n_target_cells == len(targets)
    env.step(sample_actions(env))
    assert env.render().splitlines()[0] == f"{env.task_id} t=1"
    img = make(task_id, render_mode="rgb_array")
    img.reset(seed=3)
    frame = img.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame != 255).any()
    assert make(task_id).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        make(task_id, render_mode="human")


def test_overrides_are_validated():
    with pytest.raises(ValueError, match="unknown key"):
        parallel_env("catmouse-grid-v0", no_such_param=3)
