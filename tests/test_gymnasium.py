"""Gymnasium adapters: registration, env_checker, joint view == functional env, VectorEnv.

Parametrised over every registered task. ``max_steps`` is shortened (the same override
as in test_pettingzoo.py, so compiled functions are shared within one pytest process).
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import gymnasium
import jax
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode
from space_bounds import UNBOUNDED

import swarm_bench
from swarm_bench.core.wrappers import AutoReset, Batched
from swarm_bench.gymnasium import SwarmGymEnv, SwarmVectorEnv, draw_seeds, register_all
from swarm_bench.registry import _load_specs, resolve

TASKS = swarm_bench.task_ids()
SHORT = 4
EXPECTED_IDS = {
    "catmouse-grid-v0": "swarm_bench/CatMouseGrid-v0",
    "lumberjacks-grid-v0": "swarm_bench/LumberjacksGrid-v0",
    "catmouse-continuous-v0": "swarm_bench/CatMouseContinuous-v0",
}


def gym_id(task_id: str) -> str:
    return resolve(task_id).gym_id


def short(task_id: str) -> dict:
    names = {f.name for f in dataclasses.fields(resolve(task_id).env_class().default_config())}
    assert "max_steps" in names, f"{task_id} has no max_steps parameter"
    return {"max_steps": SHORT}


def reference_key(seed: int):
    """The JAX key an adapter derives from ``reset(seed=seed)``."""
    s = draw_seeds(seeding.np_random(seed)[0])
    return jax.random.fold_in(jax.random.key(s[0]), s[1])


def random_joint(fenv, rng, lead=()):
    shape = (*lead, *fenv.action_shape)
    if fenv.discrete_actions:
        return rng.integers(0, fenv.action_space.n, size=shape).astype(np.int32)
    lo, hi = fenv.action_space.low, fenv.action_space.high
    return rng.uniform(lo, hi, size=shape).astype(np.float32)


@pytest.mark.parametrize("task_id", TASKS)
def test_registered_after_import(task_id):
    spec = resolve(task_id)
    assert spec.gym_id, f"{spec.source} declares no gym_id"
    if task_id in EXPECTED_IDS:
        assert spec.gym_id == EXPECTED_IDS[task_id]
    assert spec.gym_id.startswith("swarm_bench/") and spec.gym_id.endswith(f"-v{spec.version}")
    gspec = gymnasium.spec(spec.gym_id)
    assert gspec.kwargs == {"task_id": task_id}
    assert gspec.vector_entry_point == "swarm_bench.gymnasium:SwarmVectorEnv"


def test_register_all_is_idempotent_and_quiet():
    before = {k: v for k, v in gymnasium.registry.items() if k.startswith("swarm_bench/")}
    assert len(before) == len([s for s in _load_specs().values() if s.gym_id])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_all()
        register_all()
    after = {k: v for k, v in gymnasium.registry.items() if k.startswith("swarm_bench/")}
    assert after == before


def test_usage_table_lists_every_registered_gymnasium_id():
    # docs/usage.md's table of Gymnasium ids, read from the file, against the live registry.
    import re
    from pathlib import Path

    usage = (Path(__file__).resolve().parents[1] / "docs" / "usage.md").read_text(encoding="utf-8")
    section = usage[usage.index("## 3. Gymnasium"):]
    section = section[:section.index("\n## ", 1)]
    row = r"^\| ([a-z0-9-]+-v\d+) \| `(swarm_bench/[A-Za-z0-9]+-v\d+)` \|$"
    table = dict(re.findall(row, section, re.M))
    registered = {spec.kwargs["task_id"]: gid for gid, spec in gymnasium.registry.items()
                  if gid.startswith("swarm_bench/")}
    assert len(registered) >= 5 and table == registered, (
        f"docs/usage.md lists {table}, registered: {registered}")


def test_import_registers_without_heavy_imports():
    code = ("import sys, gymnasium, swarm_bench; "
            "ids = [k for k in gymnasium.registry if k.startswith('swarm_bench/')]; "
            "heavy = [m for m in ('jax', 'mujoco', 'flax', 'pettingzoo') if m in sys.modules]; "
            "print(len(ids), heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    n = len([s for s in _load_specs().values() if s.gym_id])
    assert out.stdout.strip() == f"{n} []"


@pytest.mark.parametrize("task_id", TASKS)
def test_env_checker(task_id):
    env = gymnasium.make(gym_id(task_id), **short(task_id))
    assert isinstance(env.unwrapped, SwarmGymEnv)
    check_env(env.unwrapped)


@pytest.mark.parametrize("task_id", [t for t in TASKS if t not in UNBOUNDED])
def test_env_checker_does_not_warn(task_id):
    """Real bounds on every space: Gymnasium's checker has nothing to warn about (the
    render-mode part is test_env_checker's; it opens windows). The UNBOUNDED tasks'
    warnings are checked by test_pettingzoo.py's conformance test."""
    env = SwarmGymEnv(task_id, **short(task_id))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("task_id", TASKS)
def test_joint_view_matches_functional_env(task_id):
    env = gymnasium.make(gym_id(task_id), **short(task_id))
    fenv = env.unwrapped.env
    n = fenv.num_agents
    if fenv.discrete_actions:
        assert isinstance(env.action_space, gymnasium.spaces.MultiDiscrete)
        np.testing.assert_array_equal(env.action_space.nvec, [fenv.action_space.n] * n)
    else:
        assert isinstance(env.action_space, gymnasium.spaces.Box)
        assert env.action_space.shape == (n * int(np.prod(fenv.action_space.shape)),)
    assert env.observation_space.shape == (fenv.global_state_size,)

    f_reset, f_step, f_global = jax.jit(fenv.reset), jax.jit(fenv.step), jax.jit(fenv.global_state)
    obs, info = env.reset(seed=11)
    state, ts = f_reset(reference_key(11))
    np.testing.assert_array_equal(obs, np.asarray(f_global(state)))
    rng = np.random.default_rng(1)
    for t in range(SHORT):
        joint = random_joint(fenv, rng)
        obs, reward, term, trunc, info = env.step(joint.reshape(-1) if not fenv.discrete_actions else joint)
        state, ts = f_step(state, joint)
        np.testing.assert_array_equal(obs, np.asarray(f_global(state)))
        np.testing.assert_allclose(info["agent_rewards"], np.asarray(ts.reward))
        assert reward == pytest.approx(float(np.sum(np.asarray(ts.reward))), rel=1e-6)
        assert term is bool(ts.terminated) and trunc is bool(ts.truncated)
        comm_key = "comm" if "comm" in ts.info else "comm_neighbours"   # swarms: a neighbour table
        np.testing.assert_array_equal(info[comm_key], np.asarray(ts.info[comm_key]))
        if term or trunc:
            assert t == SHORT - 1 or term
            break
    else:
        pytest.fail("episode did not end at max_steps")
    with pytest.raises(ValueError, match="episode is over"):
        env.step(env.action_space.sample())


@pytest.mark.parametrize("task_id", TASKS)
def test_joint_view_rejects_bad_actions(task_id):
    env = gymnasium.make(gym_id(task_id), **short(task_id)).unwrapped
    env.reset(seed=0)
    good = env.action_space.sample()
    with pytest.raises(ValueError, match="joint action has shape"):
        env.step(good[:-1])
    bad = good.copy()
    if env.env.discrete_actions:
        bad[-1] = env.env.action_space.n
        with pytest.raises(ValueError, match=rf"agent 'agent_{env.env.num_agents - 1}'.*out of range"):
            env.step(bad)
    else:
        bad[-1] = np.nan
        with pytest.raises(ValueError, match=rf"agent 'agent_{env.env.num_agents - 1}'.*NaN"):
            env.step(bad)
    env.step(good)


def test_overrides_reach_the_task():
    env = gymnasium.make("swarm_bench/CatMouseGrid-v0", max_steps=2, n_mice=1)
    assert env.unwrapped.env.cfg.n_mice == 1
    with pytest.raises(ValueError, match="unknown key"):
        gymnasium.make("swarm_bench/CatMouseGrid-v0", n_dogs=1)


@pytest.mark.parametrize("task_id", TASKS)
def test_vector_env_matches_batched_functional_env(task_id):
    num = 3
    venv = gymnasium.make_vec(gym_id(task_id), num_envs=num, vectorization_mode="vector_entry_point",
                              autoreset_mode=AutoresetMode.SAME_STEP, **short(task_id))
    assert isinstance(venv, SwarmVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    fenv = venv.env
    assert venv.observation_space.shape == (num, fenv.global_state_size)
    assert venv.action_space.shape == (num, *venv.single_action_space.shape)

    ref = Batched(AutoReset(fenv), num)
    r_reset, r_step, r_global = jax.jit(ref.reset), jax.jit(ref.step), jax.jit(ref.global_state)
    obs, _ = venv.reset(seed=5)
    rstate, _ = r_reset(reference_key(5))
    np.testing.assert_array_equal(obs, np.asarray(r_global(rstate)))
    rng = np.random.default_rng(2)
    team_return = np.zeros(num, np.float32)
    ended = np.zeros(num, bool)
    for _ in range(SHORT + 1):
        joint = random_joint(fenv, rng, lead=(num,))
        obs, rew, term, trunc, info = venv.step(joint.reshape(num, -1))
        rstate, rts = r_step(rstate, joint)
        team_return += rew
        np.testing.assert_array_equal(obs, np.asarray(r_global(rstate)))
        np.testing.assert_allclose(rew, np.asarray(rts.reward).sum(-1), rtol=1e-6)
        np.testing.assert_array_equal(term, np.asarray(rts.terminated))
        done = term | trunc
        np.testing.assert_array_equal(info["_final_obs"], done)
        np.testing.assert_array_equal(info["final_obs"][done],
                                      np.asarray(rts.info["final_global_state"])[done])
        np.testing.assert_allclose(info["episode_return"][done], team_return[done], rtol=1e-5)
        team_return[done] = 0.0
        ended |= done
    assert ended.all(), "every sub-env should have ended within max_steps + 1 steps"
    with pytest.raises(ValueError, match="batched actions have shape"):
        venv.step(joint.reshape(num, -1)[:, :1])
    if fenv.discrete_actions:
        bad = joint.reshape(num, -1).copy()
        bad[1, 0] = -3
        with pytest.raises(ValueError, match="env 1, agent 'agent_0'.*out of range"):
            venv.step(bad)
    venv.close()


def test_make_vec_defaults_to_the_jax_vector_env():
    venv = gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=2, max_steps=SHORT)
    assert isinstance(venv, SwarmVectorEnv) and venv.num_envs == 2
    with pytest.raises(ValueError, match="num_envs"):
        SwarmVectorEnv("catmouse-grid-v0", num_envs=0)
