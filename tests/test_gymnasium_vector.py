"""SwarmVectorEnv's autoreset modes and Gymnasium's vector wrappers on top of it.

The reference for every mode is Gymnasium's own ``SyncVectorEnv`` over :class:`LaneEnv`
(one sub-env, reset from the keys the vector env uses), so "same semantics as
Gymnasium" is checked step by step, not restated. Each wrapper of
``gymnasium.wrappers.vector.__all__`` either has a case here (wrapped rollout compared
with the raw rollout of the same env, same seed and actions) or a reason in
``NOT_APPLICABLE``.
"""

from __future__ import annotations

import copy
import functools

import gymnasium
import gymnasium.wrappers as single_wrappers
import gymnasium.wrappers.vector as vw
import jax
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorObservationWrapper
from gymnasium.wrappers.utils import RunningMeanStd

import swarm_bench
from swarm_bench.gymnasium import SwarmVectorEnv, draw_seeds, global_state_space, joint_action_space

MODES = list(AutoresetMode)
GRID_TASKS = ["catmouse-grid-v0", "lumberjacks-grid-v0"]
NUM = 3
SHORT = 4


@functools.cache
def vec(task_id: str, mode: AutoresetMode, num: int = NUM) -> SwarmVectorEnv:
    """One compiled vector env per (task, mode), reused by the tests (reset(seed) restarts it)."""
    return SwarmVectorEnv(task_id, num_envs=num, autoreset_mode=mode, max_steps=SHORT)


@functools.cache
def jitted(task_id: str):
    """The task (same config as :func:`vec`'s) and its jitted functions, shared by the lanes."""
    fenv = swarm_bench.make(task_id, max_steps=SHORT)
    return fenv, jax.jit(fenv.reset), jax.jit(fenv.step), jax.jit(fenv.global_state)


class LaneEnv(gymnasium.Env):
    """One sub-env of :class:`SwarmVectorEnv` as a plain Gymnasium env.

    Its first reset uses ``first_key`` (its lane of ``Batched.reset``), later ones the key
    in its last state, as ``AutoReset`` does; so Gymnasium's ``SyncVectorEnv`` of these
    must produce exactly what the vector env produces, in every autoreset mode.
    """

    def __init__(self, task_id, first_key):
        self.fenv, self._reset, self._step, self._gs = jitted(task_id)
        self.first_key, self.inner = first_key, None
        self.observation_space = global_state_space(self.fenv)
        self.action_space = joint_action_space(self.fenv)

    def reset(self, *, seed=None, options=None):
        assert seed is None, "the reference only replays unseeded resets"
        self.inner, _ = self._reset(self.first_key if self.inner is None else self.inner.key)
        return np.asarray(self._gs(self.inner), np.float32), {}

    def step(self, action):
        a = np.asarray(action)
        a = a.astype(np.int32) if self.fenv.discrete_actions else a.reshape(self.fenv.action_shape)
        self.inner, ts = self._step(self.inner, a)
        return (np.asarray(self._gs(self.inner), np.float32), float(np.sum(np.asarray(ts.reward))),
                bool(ts.terminated), bool(ts.truncated), {})


def random_actions(venv, rng, steps: int) -> list[np.ndarray]:
    """``steps`` joint actions ``[num_envs, ...]`` drawn from the vector action space."""
    space = venv.single_action_space
    if isinstance(space, gymnasium.spaces.MultiDiscrete):
        return [rng.integers(0, space.nvec, size=(venv.num_envs, *space.shape)) for _ in range(steps)]
    return [rng.uniform(space.low, space.high, size=(venv.num_envs, *space.shape)).astype(np.float32)
            for _ in range(steps)]


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("task_id", GRID_TASKS)
def test_autoreset_mode_matches_sync_vector_env(task_id, mode):
    venv = vec(task_id, mode)
    assert venv.metadata["autoreset_mode"] is mode
    assert SwarmVectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP  # class default intact
    assert venv.env.config_hash == jitted(task_id)[0].config_hash  # the lanes run the same task
    seed = 5
    s = draw_seeds(seeding.np_random(seed)[0])  # the key the vector env derives from reset(seed)
    lanes = jax.random.split(jax.random.fold_in(jax.random.key(s[0]), s[1]), NUM)
    ref = SyncVectorEnv([functools.partial(LaneEnv, task_id, lanes[i]) for i in range(NUM)],
                        autoreset_mode=mode)
    np.testing.assert_array_equal(venv.reset(seed=seed)[0], ref.reset()[0])
    prev_done = np.zeros(NUM, bool)
    reset_steps = 0
    for t, joint in enumerate(random_actions(venv, np.random.default_rng(3), 3 * SHORT)):
        if t == 2:  # restart sub-env 0 mid-episode, so that the sub-envs end on different steps
            mask = np.arange(NUM) == 0
            np.testing.assert_array_equal(venv.reset(options={"reset_mask": mask})[0],
                                          ref.reset(options={"reset_mask": mask})[0])
            prev_done &= ~mask
        obs, rew, term, trunc, info = venv.step(joint)
        robs, rrew, rterm, rtrunc, rinfo = ref.step(joint)
        np.testing.assert_array_equal(obs, robs)
        np.testing.assert_allclose(rew, rrew, rtol=1e-6)
        np.testing.assert_array_equal(term, rterm)
        np.testing.assert_array_equal(trunc, rtrunc)
        done = term | trunc
        if mode is AutoresetMode.SAME_STEP:
            np.testing.assert_array_equal(info["_final_obs"], done)
            for i in np.flatnonzero(done):
                np.testing.assert_array_equal(info["final_obs"][i], rinfo["final_obs"][i])
        else:
            assert "final_obs" not in info
        if mode is AutoresetMode.NEXT_STEP and prev_done.any():
            # the step after a done: the new episode's first obs, reward 0, not done
            reset_steps += 1
            assert (rew[prev_done] == 0).all() and not done[prev_done].any()
            assert (info["agent_rewards"][prev_done] == 0).all()
        if mode is AutoresetMode.DISABLED and done.any():
            with pytest.raises(ValueError, match=r"ended and autoreset_mode is DISABLED.*reset_mask"):
                venv.step(joint)
            np.testing.assert_array_equal(venv.reset(options={"reset_mask": done})[0],
                                          ref.reset(options={"reset_mask": done})[0])
            done = np.zeros(NUM, bool)
        prev_done = done
    if mode is AutoresetMode.NEXT_STEP:
        assert reset_steps >= 2, "the rollout should contain reset steps"


def test_seeded_masked_reset_starts_sub_envs_as_a_full_reset_does():
    venv = vec("catmouse-grid-v0", AutoresetMode.NEXT_STEP)
    full, _ = venv.reset(seed=9)
    venv.reset(seed=1)
    for joint in random_actions(venv, np.random.default_rng(0), 2):
        before, *_ = venv.step(joint)
    mask = np.array([False, True, False])
    obs, _ = venv.reset(seed=9, options={"reset_mask": mask})
    np.testing.assert_array_equal(obs[1], full[1])
    np.testing.assert_array_equal(obs[~mask], before[~mask])  # the others keep their episode


def test_autoreset_mode_and_reset_mask_errors():
    with pytest.raises(ValueError, match=r"autoreset_mode='sometimes'.*AutoresetMode.NEXT_STEP"):
        SwarmVectorEnv("catmouse-grid-v0", num_envs=2, autoreset_mode="sometimes")
    venv = gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=NUM, max_steps=SHORT,
                              autoreset_mode="SameStep")  # also by value, through make_vec
    assert venv.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    default = gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=NUM, max_steps=SHORT)
    assert default.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    venv = vec("catmouse-grid-v0", AutoresetMode.NEXT_STEP)
    venv.reset(seed=0)
    for bad, msg in [([True, False, True], "NumPy bool array of shape"),
                     (np.ones(NUM + 1, bool), r"shape \(3,\)"),
                     (np.ones(NUM, np.int64), "bool array"),
                     (np.zeros(NUM, bool), "selects no sub-env")]:
        with pytest.raises(ValueError, match=msg):
            venv.reset(options={"reset_mask": bad})


# ------------------------------------------------------------------ vector wrappers
def rollout(env, actions, seed: int = 7):
    """Reset ``env`` with ``seed`` and step ``actions``; finished sub-envs of a DISABLED env
    are restarted with a masked reset. Returns the reset obs and ``[(obs, rew, term, trunc,
    info)]`` per step."""
    first, _ = env.reset(seed=seed)
    disabled = env.metadata["autoreset_mode"] is AutoresetMode.DISABLED
    out = []
    for a in actions:
        # A copy: RecordEpisodeStatistics's info["_episode"] is the array its masked reset
        # later clears in place (Gymnasium 1.4 aliasing), which would rewrite history.
        # (and a copy of the action: VectorizeTransformAction writes its output into it).
        step = copy.deepcopy(env.step(np.array(a)))
        out.append(step)
        done = step[2] | step[3]
        if disabled and done.any():
            env.reset(options={"reset_mask": np.asarray(done)})
    return first, out


def _obs_case(transform):
    """A case for a wrapper that maps each observation batch ``raw -> transform(raw, env)``."""

    def check(w, r, wrapped, base):
        for (wo, *_a), (ro, *_b) in zip(w[1], r[1], strict=True):
            np.testing.assert_allclose(wo, transform(ro, base), rtol=1e-6)
        np.testing.assert_allclose(w[0], transform(r[0], base), rtol=1e-6)
    return check


def _reward_check(transform):
    def check(w, r, wrapped, base):
        for (_, wr, *_a), (_, rr, *_b) in zip(w[1], r[1], strict=True):
            np.testing.assert_allclose(wr, transform(rr), rtol=1e-6)
    return check


def _same_rollout(w, r, wrapped, base):
    for (wo, wr, wt, wu, _), (ro, rr, rt, ru, _) in zip(w[1], r[1], strict=True):
        np.testing.assert_array_equal(wo, ro)
        np.testing.assert_array_equal(wr, rr)
        np.testing.assert_array_equal(wt | wu, rt | ru)


def _rescale_obs(raw, base):
    space = base.single_observation_space
    return -1.0 + 2.0 * (raw - space.low) / (space.high - space.low)


def _check_normalize_obs(w, r, wrapped, base):
    rms = RunningMeanStd(shape=base.single_observation_space.shape)  # replays the raw stream
    for wo, ro in [(w[0], r[0])] + [(a[0], b[0]) for a, b in zip(w[1], r[1], strict=True)]:
        rms.update(ro)
        np.testing.assert_allclose(wo, (ro - rms.mean) / np.sqrt(rms.var + 1e-8), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(wrapped.obs_rms.mean, rms.mean, rtol=1e-6)


def _check_normalize_reward(w, r, wrapped, base):
    # One scale for the whole batch at each step: raw = normalised * sqrt(var + eps), where
    # var is that of the discounted returns the wrapper accumulated from the raw rewards.
    (_, wr, *_), (_, rr, *_) = w[1][-1], r[1][-1]
    np.testing.assert_allclose(wr * np.sqrt(wrapped.return_rms.var + 1e-8), rr, rtol=1e-5)
    ratios = [b[1] / a[1] for a, b in zip(w[1], r[1], strict=True) if np.all(a[1] != 0)]
    assert ratios and all(np.allclose(x, x[0], rtol=1e-5) for x in ratios)
    assert not np.allclose(ratios[0][0], 1.0)


def _check_episode_statistics(w, r, wrapped, base):
    ended = 0
    for (*_a, winfo), (*_b, rinfo) in zip(w[1], r[1], strict=True):
        done = rinfo["_episode_return"]
        assert ("episode" in winfo) == done.any()
        if done.any():
            np.testing.assert_array_equal(winfo["_episode"], done)
            np.testing.assert_allclose(winfo["episode"]["r"][done], rinfo["episode_return"][done], rtol=1e-5)
            np.testing.assert_array_equal(winfo["episode"]["l"][done], rinfo["episode_length"][done])
            ended += int(done.sum())
    assert ended >= NUM and wrapped.episode_count == ended


def _check_dict_info_to_list(w, r, wrapped, base):
    for (*_a, winfo), (*_b, rinfo) in zip(w[1], r[1], strict=True):
        assert isinstance(winfo, list) and len(winfo) == NUM
        for i, d in enumerate(winfo):
            np.testing.assert_array_equal(d["agent_rewards"], rinfo["agent_rewards"][i])
            assert ("episode_return" in d) == bool(rinfo["_episode_return"][i])


def _flip(a, space):
    return space.nvec - 1 - a


#: name -> (build(env) -> wrapped, map of the wrapped env's action to the raw one, check)
CASES = {
    "TransformObservation": (
        lambda e: vw.TransformObservation(e, lambda o: 2.0 * o, e.observation_space),
        None, _obs_case(lambda o, b: 2.0 * o)),
    "VectorizeTransformObservation": (
        lambda e: vw.VectorizeTransformObservation(
            e, single_wrappers.TransformObservation, func=lambda o: o - 1.0,
            observation_space=e.single_observation_space),
        None, _obs_case(lambda o, b: o - 1.0)),
    "FlattenObservation": (vw.FlattenObservation, None,
                           _obs_case(lambda o, b: o.reshape(len(o), -1))),
    "ReshapeObservation": (
        lambda e: vw.ReshapeObservation(e, (e.single_observation_space.shape[0], 1)),
        None, _obs_case(lambda o, b: o[..., None])),
    "RescaleObservation": (lambda e: vw.RescaleObservation(e, np.float32(-1.0), np.float32(1.0)), None,
                           _obs_case(_rescale_obs)),
    "DtypeObservation": (lambda e: vw.DtypeObservation(e, np.float64), None,
                         _obs_case(lambda o, b: o.astype(np.float64))),
    "NormalizeObservation": (vw.NormalizeObservation, None, _check_normalize_obs),
    "TransformAction": (
        lambda e: vw.TransformAction(e, lambda a: _flip(a, e.single_action_space), e.action_space),
        lambda a, e: _flip(a, e.single_action_space), _same_rollout),
    "VectorizeTransformAction": (
        lambda e: vw.VectorizeTransformAction(
            e, single_wrappers.TransformAction, func=lambda a: _flip(a, e.single_action_space),
            action_space=e.single_action_space),
        lambda a, e: _flip(a, e.single_action_space), _same_rollout),
    "TransformReward": (lambda e: vw.TransformReward(e, lambda r: 3.0 * r), None,
                        _reward_check(lambda r: 3.0 * r)),
    "VectorizeTransformReward": (
        lambda e: vw.VectorizeTransformReward(e, single_wrappers.TransformReward, func=lambda r: r + 1.0),
        None, _reward_check(lambda r: r + 1.0)),
    "ClipReward": (lambda e: vw.ClipReward(e, -1.0, 5.0), None,
                   _reward_check(lambda r: np.clip(r, -1.0, 5.0))),
    "NormalizeReward": (lambda e: vw.NormalizeReward(e, gamma=0.9), None, _check_normalize_reward),
    "RecordEpisodeStatistics": (vw.RecordEpisodeStatistics, None, _check_episode_statistics),
    "DictInfoToList": (vw.DictInfoToList, None, _check_dict_info_to_list),
}
#: Box-action wrappers, on the continuous task (grid tasks have MultiDiscrete actions):
#: name -> (build, make a wrapped-env action from a valid one, what the env must receive).
BOX_ACTION_CASES = {
    # Actions beyond the bounds reach the env clipped.
    "ClipAction": (vw.ClipAction, lambda a: 3.0 * a, lambda w, space: np.clip(w, space.low, space.high)),
    # Actions in [0, 1] reach the env mapped linearly onto [low, high].
    "RescaleAction": (lambda e: vw.RescaleAction(e, *(np.full(e.single_action_space.shape, v, np.float32)
                                                       for v in (0.0, 1.0))),
                      lambda a: (a - a.min()) / (a.max() - a.min()),
                      lambda w, space: space.low + (space.high - space.low) * w),
}
NOT_APPLICABLE = {
    "FilterObservation": "Dict/Tuple observations only; ours is one Box",
    "GrayscaleObservation": "RGB image observations ([H, W, 3] uint8) only",
    "ResizeObservation": "image observations only (2-D/3-D Box); ours is a flat state vector",
    "RecordVideo": "records env.render() frames; SwarmVectorEnv does not render (use gymnasium.make)",
    "HumanRendering": "shows env.render() frames; SwarmVectorEnv does not render",
    "ArrayConversion": "array-framework conversion (needs array-api-compat); ours returns NumPy",
    "JaxToNumpy": "for envs that return JAX arrays; ours already returns NumPy",
    "JaxToTorch": "for envs that return JAX arrays; ours already returns NumPy",
    "NumpyToTorch": "framework conversion to torch (not a dependency); spaces are untouched",
}


def test_every_vector_wrapper_is_covered():
    covered = set(CASES) | set(BOX_ACTION_CASES) | set(NOT_APPLICABLE)
    assert covered == set(vw.__all__), "classify the new/removed gymnasium.wrappers.vector entries"


def _refused(name: str, mode: AutoresetMode) -> bool:
    """Gymnasium's own rules: observation wrappers need NEXT_STEP or DISABLED,
    NormalizeObservation NEXT_STEP only."""
    if name == "NormalizeObservation":
        return mode is not AutoresetMode.NEXT_STEP
    return mode is AutoresetMode.SAME_STEP and issubclass(getattr(vw, name), VectorObservationWrapper)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("name", sorted(CASES))
def test_vector_wrapper(name, mode):
    base = vec("catmouse-grid-v0", mode)
    build, act_map, check = CASES[name]
    if _refused(name, mode):
        with pytest.raises(ValueError, match="autoreset_mode"):
            build(base)
        return
    wrapped = build(base)
    actions = random_actions(base, np.random.default_rng(4), 3 * SHORT)
    w = rollout(wrapped, actions)
    r = rollout(base, [act_map(a, base) if act_map else a for a in actions])
    check(w, r, wrapped, base)


@pytest.mark.parametrize("name", sorted(BOX_ACTION_CASES))
def test_box_action_wrapper(name):
    base = vec("catmouse-continuous-v0", AutoresetMode.NEXT_STEP, num=2)
    build, to_wrapped, to_raw = BOX_ACTION_CASES[name]
    space = base.single_action_space
    actions = random_actions(base, np.random.default_rng(5), 3)
    sent = [to_raw(to_wrapped(a), space) for a in actions]
    # the wrapper does change what the env receives
    assert not all(np.array_equal(to_wrapped(a), x) for a, x in zip(actions, sent, strict=True))
    w = rollout(build(base), [to_wrapped(a) for a in actions])
    r = rollout(base, sent)
    for (wo, wr, *_), (ro, rr, *_) in zip(w[1], r[1], strict=True):
        np.testing.assert_allclose(wo, ro, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(wr, rr, rtol=1e-5, atol=1e-6)


def test_make_vec_wrappers_run_through_sync_mode():
    """Gymnasium refuses ``wrappers=`` for a vector entry point; ``vectorization_mode="sync"``
    applies them to each single-agent env instead (documented in docs/usage.md)."""
    stack = functools.partial(single_wrappers.FrameStackObservation, stack_size=2)
    with pytest.raises(gymnasium.error.Error, match="wrappers"):
        gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=2, max_steps=SHORT, wrappers=[stack])
    envs = gymnasium.make_vec("swarm_bench/CatMouseGrid-v0", num_envs=2, max_steps=SHORT,
                              vectorization_mode="sync", wrappers=[stack],
                              vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})
    size = envs.envs[0].unwrapped.env.global_state_size
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, 2, size)
    np.testing.assert_array_equal(obs[:, 0], obs[:, 1])  # padded with the reset obs
    for _ in range(SHORT):
        last = obs
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        np.testing.assert_array_equal(obs[~(term | trunc), 0], last[~(term | trunc), 1])
    assert (term | trunc).all() and info["_final_obs"].all()
    np.testing.assert_array_equal(info["final_obs"][0][0], last[0, 1])
