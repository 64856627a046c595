"""Tests of swarm_bench.evaluation and swarm_bench.policies."""

import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct
from gymnasium import spaces

import swarm_bench
from swarm_bench import evaluation, policies, stats
from swarm_bench.core.types import Env, LocalityView, Timestep

GAMMA = 0.9


@dataclasses.dataclass(frozen=True)
class _CountCfg:
    max_steps: int = 6
    truncate: bool = True


@struct.dataclass
class _CountState:
    key: jax.Array
    t: jax.Array
    length: jax.Array  # step at which the episode terminates (may exceed max_steps)


class CountEnv(Env):
    """Hand-checkable env: agent i earns (i + 1) * (action_i + 1) per step, forever.

    Terminates at step ``length`` (uniform in 1..8, drawn at reset); truncated at
    ``max_steps``. It keeps paying after the end, so unmasked sums would be wrong.
    Target 0 is inactive exactly at t == length (so only a frozen final state shows it
    caught); target 1 is never caught. ``belief_error`` is t for every agent.
    """

    num_agents = 2
    observation_space = spaces.Box(0.0, 100.0, (1,), np.float32)
    action_space = spaces.Discrete(3)
    global_state_size = 1
    task_id = "count-test"

    def __init__(self, cfg=_CountCfg()):
        self.cfg = cfg

    @staticmethod
    def draw_length(reset_key):
        return jax.random.randint(reset_key, (), 1, 9)

    def _ts(self, s, reward):
        terminated = s.t >= s.length
        truncated = (s.t >= self.cfg.max_steps) & ~terminated & self.cfg.truncate
        obs = jnp.full((2, 1), s.t, jnp.float32)
        info = {"belief_error": jnp.full((2,), s.t, jnp.float32)}
        return Timestep(obs, reward, terminated, truncated, info)

    def reset(self, key):
        s = _CountState(key=key, t=jnp.int32(0), length=self.draw_length(key))
        return s, self._ts(s, jnp.zeros((2,), jnp.float32))

    def step(self, state, actions):
        actions = self.check_actions(actions)
        s = state.replace(t=state.t + 1)
        reward = (jnp.arange(2) + 1.0) * (actions + 1.0)
        return s, self._ts(s, reward.astype(jnp.float32))

    def global_state(self, state):
        return state.t[None].astype(jnp.float32)

    def locality_view(self, state):
        return LocalityView(agent_pos=jnp.zeros((2, 2)), target_pos=jnp.zeros((2, 2)),
                            target_active=jnp.array([state.t != state.length, True]),
                            target_value=jnp.ones((2,)))


def _const_policy(params, obs, global_state, key, state=None):
    assert state is not None  # evaluate passes the state to act_fns that accept it
    return jnp.full((2,), params, jnp.int32)


def test_count_env_closed_forms():
    env = CountEnv()
    keys = evaluation.eval_keys(0, 32)
    res = evaluation.evaluate(env, _const_policy, jnp.int32(1), keys, gamma=GAMMA)
    # The documented derivation: episode key -> (reset key, action key).
    length = np.array([int(env.draw_length(jax.random.split(k)[0])) for k in keys])
    steps = np.minimum(length, env.cfg.max_steps)
    assert (length > 6).any() and (length <= 6).any()  # both terminated and truncated episodes
    np.testing.assert_array_equal(res["episode_length"], steps)
    # Action 1 -> per-step rewards (2, 4).
    np.testing.assert_allclose(res["return_per_agent"], np.stack([2 * steps, 4 * steps], 1))
    np.testing.assert_allclose(res["team_return"], 6 * steps)
    disc = 6 * (1 - GAMMA**steps) / (1 - GAMMA)
    np.testing.assert_allclose(res["discounted_return"], disc, rtol=1e-5)
    np.testing.assert_allclose(res["catch_rate"], np.where(length <= 6, 0.5, 0.0))
    np.testing.assert_allclose(res["belief_error"], (steps + 1) / 2, rtol=1e-6)
    assert res["team_return"].shape == (32,) and res["return_per_agent"].shape == (32, 2)


def test_act_fn_without_state_and_chunking():
    env = CountEnv()
    keys = evaluation.eval_keys(3, 10)

    def no_state(params, obs, global_state, key):  # learned-policy signature
        return jnp.zeros((2,), jnp.int32)

    full = evaluation.evaluate(env, no_state, None, keys, gamma=GAMMA)
    np.testing.assert_allclose(full["team_return"], 3 * full["episode_length"])
    chunked = evaluation.evaluate(env, no_state, None, keys, gamma=GAMMA, batch_size=4)
    for k in full:
        np.testing.assert_array_equal(full[k], chunked[k])


def test_broken_time_limit_and_bad_input():
    env = CountEnv(_CountCfg(max_steps=3, truncate=False))
    with pytest.raises(RuntimeError, match="did not end"):
        evaluation.evaluate(env, _const_policy, jnp.int32(0), evaluation.eval_keys(0, 16))
    with pytest.raises(ValueError, match="episodes"):
        evaluation.eval_keys(0, 0)
    with pytest.raises(ValueError, match="episodes"):
        evaluation.evaluate(env, _const_policy, 0, jax.random.key(0))
    with pytest.raises(ValueError, match="gamma"):
        evaluation.evaluate(env, _const_policy, 0, jax.random.key(0), episodes=2, gamma=1.5)


def test_eval_keys_deterministic_and_disjoint_from_training():
    a = jax.random.key_data(evaluation.eval_keys(0, 8))
    np.testing.assert_array_equal(a, jax.random.key_data(evaluation.eval_keys(0, 8)))
    b = jax.random.key_data(evaluation.eval_keys(1, 8))
    assert not np.array_equal(a, b)
    train = [jax.random.key_data(jax.random.key(s)) for s in range(8)]
    train += list(jax.random.key_data(jax.random.split(jax.random.key(0), 8)))
    flat = {tuple(np.asarray(k).ravel()) for k in train}
    assert not flat & {tuple(np.asarray(k).ravel()) for k in np.concatenate([a, b])}


def test_catmouse_scripted_policies():
    env = swarm_bench.make("catmouse-grid-v0", max_steps=20)
    keys = evaluation.eval_keys(0, 24)
    out, runners = {}, {}
    for name in ("random", "greedy"):
        run = runners[name] = evaluation.make_evaluator(env, policies.make_policy(name, env))
        res = run(None, keys)
        again = run(None, keys)
        for k in res:
            np.testing.assert_array_equal(res[k], again[k])  # deterministic on fixed keys
        np.testing.assert_allclose(res["team_return"], res["return_per_agent"].sum(1), rtol=1e-6)
        assert ((res["episode_length"] >= 1) & (res["episode_length"] <= 20)).all()
        # Episodes end early exactly when every mouse is caught.
        np.testing.assert_array_equal(res["catch_rate"] == 1.0, res["episode_length"] < 20)
        assert (res["catch_rate"] >= 0).all() and (res["catch_rate"] <= 1).all()
        assert np.all(np.abs(res["catch_rate"] * 6 - np.round(res["catch_rate"] * 6)) < 1e-5)
        # Reward: -1 per cat per step plus catches, so team_return >= -2 * length.
        assert (res["team_return"] >= -2 * res["episode_length"] - 1e-4).all()
        assert "belief_error" not in res
        out[name] = res
    other = runners["random"](None, evaluation.eval_keys(1, 24))
    assert not np.array_equal(other["team_return"], out["random"]["team_return"])


def test_random_policy_spaces():
    class Boxed:
        num_agents, task_id = 3, "box"
        action_space = spaces.Box(-1.0, 2.0, (2,), np.float32)

    a = policies.random_policy(Boxed())(None, None, None, jax.random.key(0))
    assert a.shape == (3, 2) and a.dtype == jnp.float32
    assert float(a.min()) >= -1.0 and float(a.max()) <= 2.0
    Boxed.action_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    with pytest.raises(ValueError, match="bounded"):
        policies.random_policy(Boxed())
    d = policies.random_policy(CountEnv())(None, None, None, jax.random.key(1))
    assert d.shape == (2,) and d.dtype == jnp.int32
    with pytest.raises(ValueError, match="unknown policy"):
        policies.make_policy("smart", CountEnv())
    with pytest.raises(ValueError, match="greedy_actions"):
        policies.greedy_policy(CountEnv())


def test_write_eval_json_layout(tmp_path):
    env = CountEnv()
    run = evaluation.make_evaluator(env, _const_policy)  # one compile for all calls
    res = {s: run(jnp.int32(s), evaluation.eval_keys(0, 12)) for s in (0, 2)}
    early = run(jnp.int32(0), evaluation.eval_keys(5, 12))
    results = {0: {100: early, 500: res[0]}, 2: {100: early, 500: res[2]}}
    path = tmp_path / "sub" / "eval.json"
    obj = evaluation.write_eval_json(str(path), "swarm-bench", "count-test", "const", results,
                                     {"config_hash": "abc", "episodes": 12, "eval_seed": 0}, n_boot=200)
    assert json.loads(path.read_text()) == obj
    assert os.listdir(path.parent) == ["eval.json"]  # no temporary file left behind
    runs = obj["swarm-bench"]["count-test"]["const"]
    assert sorted(runs) == ["run_0", "run_2"]
    r2 = runs["run_2"]
    assert sorted(r2) == ["absolute_metrics", "step_100", "step_500"]
    assert r2["step_500"]["step_count"] == 500
    assert r2["absolute_metrics"]["team_return"] == [float(x) for x in res[2]["team_return"]]
    assert r2["absolute_metrics"]["return_agent_1"] == [float(x) for x in res[2]["return_per_agent"][:, 1]]
    assert len(r2["step_100"]["belief_error"]) == 12
    per_seed = [res[0]["team_return"], res[2]["team_return"]]
    assert obj["summary"]["team_return"] == stats.summarise(per_seed, n_boot=200, seed=0)
    assert set(obj["summary"]) >= {"team_return", "discounted_return", "catch_rate", "episode_length",
                                   "belief_error", "return_agent_0", "return_agent_1"}
    meta = obj["metadata"]
    assert meta["config_hash"] == "abc" and meta["seeds"] == [0, 2] and "team_return" in meta["metrics"]
    assert list(evaluation.marl_eval_view(obj)) == ["swarm-bench"]
    with pytest.raises(ValueError, match="empty"):
        evaluation.write_eval_json(str(path), "swarm-bench", "t", "a", {}, {})
