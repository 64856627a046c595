"""Tests of catmouse-continuous: rules on hand-built states, physics vs closed forms, API."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import swarm_bench
from swarm_bench.core.config import apply_overrides
from swarm_bench.core.wrappers import AutoReset, Batched
from swarm_bench.envs.catmouse_continuous import mice
from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous, CatMouseState
from swarm_bench.envs.catmouse_continuous.scene import SceneParams, build_spec

L = 4.0


def make_env(**kw) -> CatMouseContinuous:
    return CatMouseContinuous(apply_overrides(CatMouseContinuous.default_config(), kw, "test"))


# Rules env: 3 cats, 2 mice that do not move (speeds 0), short episodes.
@pytest.fixture(scope="module")
def rules():
    env = make_env(n_cats=3, n_mice=2, mouse_speed=0.0, mouse_wander_speed=0.0, max_steps=3,
                   shaping_coef=0.0)
    return env, jax.jit(env.step)


def hand_state(env, cats, mice_pos, cat_vel=None, caught=None, t=0):
    n, m = env.num_agents, env.n_mice
    qpos = jnp.asarray(np.concatenate([np.asarray(cats, float), np.asarray(mice_pos, float)]).ravel(),
                       jnp.float32)
    vel = np.zeros((n + m, 2))
    if cat_vel is not None:
        vel[:n] = cat_vel
    caught = jnp.zeros((m,), bool) if caught is None else jnp.asarray(caught)
    return CatMouseState(jax.random.key(0), jnp.int32(t), qpos, jnp.asarray(vel.ravel(), jnp.float32),
                         jnp.zeros((m,), jnp.float32), caught)


@pytest.fixture(scope="module")
def small():
    env = swarm_bench.make("catmouse-continuous-v0", n_cats=2, n_mice=3)
    return env, jax.jit(env.reset), jax.jit(env.step)


ZERO3 = jnp.zeros((3, 2), jnp.float32)
MICE_KW = dict(sense_radius=1.0, flee_speed=1.2, wander_speed=0.5, flee_noise=0.0, wander_noise=0.0)


# ------------------------------------------------------------------ mice
def test_mouse_flees_from_seen_cat_and_ignores_unseen():
    pos = jnp.array([[2.0, 2.0]])
    active = jnp.array([True])
    lo, hi = 0.075, L - 0.075
    heading = jnp.array([math.pi / 2])
    # Seen cat to the east-north-east: run directly away at flee speed.
    v, _, fleeing = mice.mouse_velocities(jax.random.key(0), pos, heading, active,
                                          jnp.array([[2.6, 2.3]]), lo, hi, **MICE_KW)
    away = np.array([-0.6, -0.3]) / np.hypot(0.6, 0.3)
    np.testing.assert_allclose(v[0], 1.2 * away, atol=1e-5)
    assert bool(fleeing[0])
    # Unseen cat (1.5 m away): wander along the heading at wander speed.
    v, h, fleeing = mice.mouse_velocities(jax.random.key(0), pos, heading, active,
                                          jnp.array([[3.5, 2.0]]), lo, hi, **MICE_KW)
    np.testing.assert_allclose(v[0], [0.0, 0.5], atol=1e-5)
    assert not bool(fleeing[0])
    np.testing.assert_allclose(h[0], math.pi / 2, atol=1e-5)


def test_mouse_weighs_cats_by_inverse_distance():
    pos = jnp.array([[2.0, 2.0]])
    cats = jnp.array([[2.5, 2.0], [2.0, 2.8]])  # 0.5 m east, 0.8 m north
    v, _, _ = mice.mouse_velocities(jax.random.key(0), pos, jnp.zeros(1), jnp.array([True]), cats,
                                    0.075, L - 0.075, **MICE_KW)
    flee = np.array([-1.0, 0.0]) / 0.5 + np.array([0.0, -1.0]) / 0.8
    np.testing.assert_allclose(v[0], 1.2 * flee / np.linalg.norm(flee), atol=1e-5)


def test_mouse_slides_along_wall_and_escapes_corner():
    lo, hi = 0.075, L - 0.075
    # On the west wall, cat to the east and a bit north: slide south at full speed.
    v, _, _ = mice.mouse_velocities(jax.random.key(0), jnp.array([[lo, 2.0]]), jnp.zeros(1),
                                    jnp.array([True]), jnp.array([[lo + 0.5, 2.1]]), lo, hi, **MICE_KW)
    np.testing.assert_allclose(v[0], [0.0, -1.2], atol=1e-5)
    # In the south-west corner, cat 0.5 m east and 0.2 m north: escape north (along the west
    # wall, whose flee component is the smaller one), away from the south wall.
    v, _, _ = mice.mouse_velocities(jax.random.key(0), jnp.array([[lo, lo]]), jnp.zeros(1),
                                    jnp.array([True]), jnp.array([[lo + 0.5, lo + 0.2]]), lo, hi, **MICE_KW)
    np.testing.assert_allclose(v[0], [0.0, 1.2], atol=1e-5)
    # Wandering into a wall reflects the heading.
    v, h, _ = mice.mouse_velocities(jax.random.key(0), jnp.array([[hi, 2.0]]), jnp.array([0.0]),
                                    jnp.array([True]), jnp.array([[0.5, 0.5]]), lo, hi, **MICE_KW)
    np.testing.assert_allclose(v[0], [-0.5, 0.0], atol=1e-5)
    # A caught mouse does not move.
    v, _, fleeing = mice.mouse_velocities(jax.random.key(0), jnp.array([[2.0, 2.0]]), jnp.zeros(1),
                                          jnp.array([False]), jnp.array([[2.2, 2.0]]), lo, hi, **MICE_KW)
    np.testing.assert_allclose(v[0], [0.0, 0.0])
    assert not bool(fleeing[0])


def test_env_mouse_flees_in_step():
    env = make_env(n_cats=1, n_mice=2, mouse_flee_noise=0.0, mouse_wander_noise=0.0)
    s = hand_state(env, [[2.0, 2.0]], [[2.5, 2.0], [0.5, 0.5]])
    s2, _ = jax.jit(env.step)(s, jnp.zeros((1, 2)))
    p = np.asarray(s2.qpos).reshape(-1, 2)
    np.testing.assert_allclose(p[1], [2.5 + 1.5 * 0.1, 2.0], atol=1e-5)   # fled east, 0.15 m
    # The far mouse wandered at wander speed along its heading (0 rad).
    np.testing.assert_allclose(p[2], [0.5 + 0.05, 0.5], atol=1e-5)


# ------------------------------------------------------------------ catches, rewards
def test_catch_pays_exactly_the_catching_cats(rules):
    env, step = rules
    # Cats 0 and 1 within 0.2 m of mouse 0; cat 2 far from everything; mouse 1 far.
    s = hand_state(env, [[1.0, 1.0], [1.15, 1.05], [3.0, 3.0]], [[1.1, 1.0], [2.0, 3.5]])
    s2, ts = step(s, ZERO3)
    np.testing.assert_allclose(ts.reward, [-0.1 + 10.0, -0.1 + 10.0, -0.1], atol=1e-5)
    np.testing.assert_array_equal(ts.info["caught"], [True, False])
    assert int(ts.info["n_caught"]) == 1
    # One cat catching two mice at once gets 20.
    s = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[1.1, 1.0], [1.0, 1.1]])
    _, ts = step(s, ZERO3)
    np.testing.assert_allclose(ts.reward, [-0.1 + 20.0, -0.1, -0.1], atol=1e-5)
    assert bool(ts.terminated) and not bool(ts.truncated)


def test_caught_mice_stay_caught_and_leave_the_game(rules):
    env, step = rules
    s = hand_state(env, [[1.0, 1.0], [1.2, 1.6], [3.0, 3.0]], [[1.1, 1.0], [2.0, 3.5]])
    s, ts = step(s, ZERO3)
    assert bool(ts.info["caught"][0])
    # Cat 0 moves away, cat 1 still sees the caught mouse's spot: no more pay, not observed.
    s, ts = step(s, jnp.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    np.testing.assert_array_equal(ts.info["caught"], [True, False])
    np.testing.assert_allclose(ts.reward, [-0.1] * 3, atol=1e-6)
    np.testing.assert_allclose(np.asarray(s.qpos).reshape(-1, 2)[3], [1.1, 1.0], atol=1e-6)
    n, m = 3, 2
    mouse0 = np.asarray(ts.obs)[:, 4 + n + 3 * (n - 1): 4 + n + 3 * (n - 1) + 4]
    np.testing.assert_allclose(mouse0, [[0, 0, 0, 1]] * 3)   # unseen, caught flag set
    assert m == env.n_mice


def test_shaping_term_uses_nearest_seen_mouse():
    env = make_env(n_cats=2, n_mice=2, mouse_speed=0.0, mouse_wander_speed=0.0, shaping_coef=0.5)
    s = hand_state(env, [[1.0, 1.0], [3.0, 3.0]], [[1.6, 1.0], [1.0, 1.9]])
    _, ts = jax.jit(env.step)(s, jnp.zeros((2, 2)))
    # Cat 0: nearest seen mouse at 0.6 m; cat 1 sees none -> obs_radius (1 m).
    np.testing.assert_allclose(ts.reward, [-0.1 - 0.5 * 0.6, -0.1 - 0.5 * 1.0], atol=1e-5)


# ------------------------------------------------------------------ physics and walls
def test_cat_dynamics_match_explicit_euler(rules):
    env, step = rules
    s = hand_state(env, [[2.0, 2.0], [1.0, 3.0], [3.0, 1.0]], [[0.5, 0.5], [3.5, 3.5]],
                   cat_vel=[[0.3, -0.2], [0, 0], [0, 0]])
    a = jnp.array([[0.6, 0.0], [0.0, 0.0], [0.0, 0.0]])
    s2, _ = step(s, a)
    dt, b, gear = 0.1, 1.0 / 0.2, 1.0 * 5.0       # damping = m / response_time; gear = v_max * b
    v = np.array([0.3, -0.2]) + dt * (gear * np.array([0.6, 0.0]) - b * np.array([0.3, -0.2]))
    np.testing.assert_allclose(np.asarray(s2.qvel)[:2], v, atol=1e-5)
    np.testing.assert_allclose(np.asarray(s2.qpos)[:2], np.array([2.0, 2.0]) + dt * v, atol=1e-5)


def test_walls_hold_bodies_and_remove_normal_velocity(rules):
    env, step = rules
    r = 0.1
    s = hand_state(env, [[r + 0.01, 2.0], [L - r, 1.0], [2.0, 2.0]], [[0.5, 0.5], [3.5, 3.5]],
                   cat_vel=[[-1.0, 0.5], [1.0, 1.0], [0.0, 0.0]])
    s2, _ = step(s, jnp.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0]]))
    p, v = np.asarray(s2.qpos).reshape(-1, 2), np.asarray(s2.qvel).reshape(-1, 2)
    np.testing.assert_allclose(p[0, 0], r, atol=1e-6)
    np.testing.assert_allclose(p[1, 0], L - r, atol=1e-6)
    assert v[0, 0] == 0.0 and v[1, 0] == 0.0                 # normal component removed
    # Tangential component kept (explicit Euler with drag only on y).
    np.testing.assert_allclose(v[0, 1], 0.5 - 0.1 * 5.0 * 0.5, atol=1e-5)
    np.testing.assert_allclose(v[1, 1], 1.0 - 0.1 * 5.0 * 1.0, atol=1e-5)
    assert v[0, 1] != 0.0


def test_bodies_stay_inside_over_random_rollout(small):
    env, reset, step = small
    state, _ = reset(jax.random.key(3))
    qpos = []
    for k in jax.random.split(jax.random.key(4), 60):
        # Full force towards the south-west corner plus noise: cats press into the walls.
        a = jnp.clip(jax.random.uniform(k, (2, 2), minval=-1, maxval=0.3), -1, 1)
        state, _ = step(state, a)
        qpos.append(state.qpos)
    p = np.asarray(qpos).reshape(60, -1, 2)
    assert p[:, :2].min() >= 0.1 - 1e-6 and p[:, :2].max() <= L - 0.1 + 1e-6
    assert p[:, 2:].min() >= 0.075 - 1e-6 and p[:, 2:].max() <= L - 0.075 + 1e-6
    assert np.isclose(p[:, :2].min(), 0.1)                  # the cats did reach a wall


# ------------------------------------------------------------------ observations
def test_observation_masks_per_entity(rules):
    env, step = rules
    n = 3
    cats = [[1.0, 1.0], [1.5, 1.5], [3.0, 1.0]]          # cat1 0.71 m from cat0; cat2 2 m
    mice_pos = [[1.0, 1.8], [2.5, 2.5]]                  # mouse0 0.8 m from cat0; mouse1 far
    s = hand_state(env, cats, mice_pos, cat_vel=[[0.5, 0.0], [0, 0], [0, 0]])
    obs = np.asarray(jax.jit(env._get_obs)(s))
    o = obs[0]
    np.testing.assert_allclose(o[0:2], np.array([1.0, 1.0]) / L, atol=1e-6)
    np.testing.assert_allclose(o[2:4], [0.5, 0.0], atol=1e-6)              # vel / cat_max_speed
    np.testing.assert_allclose(o[4:4 + n], [1, 0, 0])
    c = 4 + n
    np.testing.assert_allclose(o[c:c + 3], [0.5, 0.5, 1.0], atol=1e-6)     # cat1 seen
    np.testing.assert_allclose(o[c + 3:c + 6], [0, 0, 0])                  # cat2 unseen: zeros
    mo = c + 3 * (n - 1)
    np.testing.assert_allclose(o[mo:mo + 4], [0.0, 0.8, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(o[mo + 4:mo + 8], [0, 0, 0, 0])
    # Cat 2's "other cats" are cat0 then cat1; it sees neither (2 m, 1.58 m).
    np.testing.assert_allclose(obs[2][c:c + 6], 0.0)
    np.testing.assert_allclose(obs[2][4:4 + n], [0, 0, 1])
    # Cat 1 sees cat0 (first slot) at (-0.5, -0.5).
    np.testing.assert_allclose(obs[1][c:c + 3], [-0.5, -0.5, 1.0], atol=1e-6)
    _, ts = step(s, ZERO3)
    np.testing.assert_array_equal(ts.info["comm"], [[0, 1, 0], [1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(ts.info["components"], [0, 0, 2])


@pytest.mark.parametrize("n,m", [(1, 1), (4, 5)])
def test_obs_shapes_follow_counts(n, m):
    env = make_env(n_cats=n, n_mice=m)
    state, ts = jax.jit(env.reset)(jax.random.key(0))
    dim = 4 + n + 3 * (n - 1) + 4 * m
    assert env.observation_space.shape == (dim,) and ts.obs.shape == (n, dim)
    assert env.global_state(state).shape == (env.global_state_size,) == (4 * n + 5 * m + 1,)
    assert env.action_space.shape == (2,) and env.num_agents == n
    v = env.locality_view(state)
    assert v.agent_pos.shape == (n, 2) and v.target_pos.shape == (m, 2)
    assert bool(jnp.all(v.target_active)) and bool(jnp.all(v.target_value == 1))


# ------------------------------------------------------------------ episode ends, robustness
def test_terminated_vs_truncated(rules):
    env, step = rules
    s = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]])
    for _ in range(2):
        s, ts = step(s, ZERO3)
        assert not bool(ts.terminated) and not bool(ts.truncated)
    s, ts = step(s, ZERO3)
    assert bool(ts.truncated) and not bool(ts.terminated)       # t == max_steps == 3
    s = hand_state(env, [[0.5, 3.5], [3.5, 0.5], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]], t=2)
    _, ts = step(s, ZERO3)
    assert bool(ts.terminated) and not bool(ts.truncated)       # all caught on the last step


def test_a_step_after_the_end_holds_the_episode_and_pays_nothing(rules):
    # The bare env does not reset: stepping an ended episode is a no-op with zero reward and
    # the end flags kept (core/types.hold_after_end), after truncation and after termination.
    env, step = rules
    push = jnp.ones((3, 2), jnp.float32)
    truncated = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]], t=3)
    caught = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]], t=1,
                        caught=[True, True])
    for s, flags in ((truncated, (False, True)), (caught, (True, False))):
        s2, ts = step(s, push)
        assert (bool(ts.terminated), bool(ts.truncated)) == flags
        assert float(jnp.max(jnp.abs(ts.reward))) == 0.0 and int(s2.t) == int(s.t)
        assert all(float(jnp.max(jnp.abs(v))) == 0.0 for k, v in ts.info.items() if k.startswith("reward/"))
        np.testing.assert_array_equal(s2.qpos, s.qpos)
        np.testing.assert_array_equal(s2.qvel, s.qvel)
    # One step before the end is an ordinary step: the cats move and the step cost is paid.
    s2, ts = step(truncated.replace(t=jnp.int32(2)), push)
    assert bool(ts.truncated) and float(jnp.min(ts.reward)) < 0
    assert not np.array_equal(s2.qpos, truncated.qpos)


def test_nonfinite_physics_terminates_without_propagating(rules):
    env, step = rules
    s = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]])
    s = s.replace(qvel=s.qvel.at[0].set(jnp.nan))
    s2, ts = step(s, ZERO3)
    assert bool(ts.terminated) and int(ts.info["nonfinite"]) > 0
    assert bool(jnp.all(jnp.isfinite(ts.obs))) and bool(jnp.all(jnp.isfinite(ts.reward)))
    np.testing.assert_array_equal(s2.qpos, s.qpos)             # previous, finite positions kept


def test_nan_action_raises_eagerly_and_is_zeroed_under_jit(rules):
    env, step = rules
    s = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]])
    bad = ZERO3.at[1, 0].set(jnp.nan)
    with pytest.raises(ValueError, match="NaN"):
        env.step(s, bad)
    s_bad, ts_bad = step(s, bad)
    s_zero, ts_zero = step(s, ZERO3)
    assert int(ts_bad.info["invalid_actions"]) == 1 and int(ts_zero.info["invalid_actions"]) == 0
    np.testing.assert_array_equal(s_bad.qpos, s_zero.qpos)


def test_wrong_action_shape_or_dtype_raises(rules):
    env, step = rules
    s = hand_state(env, [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], [[0.5, 3.5], [3.5, 0.5]])
    with pytest.raises(ValueError, match="shape"):
        step(s, jnp.zeros((2, 2)))
    with pytest.raises(ValueError, match="floating"):
        step(s, jnp.zeros((3, 2), jnp.int32))


def test_heading_mode_moves_along_heading():
    env = make_env(n_cats=1, n_mice=1, action_mode="heading", mouse_speed=0.0, mouse_wander_speed=0.0)
    assert env.action_space.shape == (1,)
    s = hand_state(env, [[2.0, 2.0]], [[0.5, 0.5]])
    s2, _ = jax.jit(env.step)(s, jnp.array([[0.25]]))        # 90 degrees: +y at full force
    np.testing.assert_allclose(np.asarray(s2.qvel)[:2], [0.0, 0.1 * 5.0], atol=1e-5)
    g = env.greedy_actions(hand_state(env, [[2.0, 2.0]], [[2.0, 1.5]]), jax.random.key(0))
    np.testing.assert_allclose(g, [[0.75]], atol=1e-5)     # mouse straight south


def test_greedy_chases_nearest_seen_mouse(rules):
    env, _ = rules
    s = hand_state(env, [[1.0, 1.0], [3.0, 3.0], [2.0, 0.5]], [[1.0, 1.5], [1.6, 1.0]])
    a = np.asarray(env.greedy_actions(s, jax.random.key(0)))
    np.testing.assert_allclose(a[0], [0.0, 1.0], atol=1e-6)   # nearest seen: mouse0 (0.5 m)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-5)   # others: random unit


# ------------------------------------------------------------------ API, determinism, scene
def test_identical_trajectories_for_one_key_and_jit_vmap(small):
    env = small[0]
    benv = Batched(AutoReset(env), num_envs=4)
    reset, step = jax.jit(benv.reset), jax.jit(benv.step)

    def rollout(seed):
        s, ts = reset(jax.random.key(seed))
        out = [ts.obs]
        for i in range(5):
            a = jax.random.uniform(jax.random.key(100 + i), (4, 2, 2), minval=-1, maxval=1)
            s, ts = step(s, a)
            out.append(ts.obs)
        return np.stack(out), ts

    a, ts = rollout(7)
    b, _ = rollout(7)
    c, _ = rollout(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.shape == (6, 4, 2, env.observation_space.shape[0])
    assert ts.reward.shape == (4, 2) and ts.info["comm"].shape == (4, 2, 2)
    assert env.task_id == "catmouse-continuous-v0"
    assert env.metric == "euclidean" and env.world_size == 4.0
    np.testing.assert_allclose([env.cat_max_speed, env.dt_control], [0.1, 0.1])
    np.testing.assert_allclose(env.mouse_max_speed, 0.15)


def test_composed_scene_loads_in_plain_mujoco():
    xml = build_spec(SceneParams(n_cats=3, n_mice=2)).to_xml()
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nq == m.nv == 10 and m.nu == 6 and m.njnt == 10
    assert not m.jnt_limited.any()
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    assert m.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert m.opt.iterations == 1 and m.opt.ls_iterations == 4 and not m.opt.gravity.any()
    d = mujoco.MjData(m)
    d.qpos[:] = np.linspace(0.5, 3.5, 10)
    d.ctrl[:] = 1.0
    for _ in range(5):
        mujoco.mj_step(m, d)
    assert d.nefc == 0 and d.ncon == 0


def test_disabled_constraint_stage_changes_no_result():
    """The scene has no constraint rows, so the default constraint="disable" only skips work."""
    import copy

    from mujoco import mjx

    fast = swarm_bench.make("catmouse-continuous", n_cats=3, n_mice=2)
    slow = swarm_bench.make("catmouse-continuous", n_cats=3, n_mice=2)
    m = copy.copy(slow.mj_model)
    m.opt.disableflags = m.opt.disableflags & ~int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    slow.mjx_model = mjx.put_model(m)
    slow._data0 = mjx.make_data(slow.mjx_model)
    assert fast.mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT

    def rollout(env):
        def body(state, key):
            state, ts = env.step(state, jax.random.uniform(key, (3, 2), minval=-1.0, maxval=1.0))
            return state, (state.qpos, state.qvel, ts.reward)
        state, _ = env.reset(jax.random.key(4))
        return jax.lax.scan(body, state, jax.random.split(jax.random.key(5), 40))[1]

    for a, b in zip(jax.jit(lambda: rollout(fast))(), jax.jit(lambda: rollout(slow))(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_overrides_are_validated():
    env = swarm_bench.make("catmouse-continuous", comm_radius=-1, arena_size=6.0, n_mice=10)
    _, ts = jax.jit(env.reset)(jax.random.key(0))
    assert not bool(jnp.any(ts.info["comm"])) and env.n_mice == 10
    for bad in ({"n_mice": 0}, {"catch_radius": 4.0}, {"obs_radius": -1.0}, {"cat_radius": 2.5},
                {"comm_radius": -2.0}, {"substeps": 1, "control_dt": 0.5}):
        with pytest.raises(ValueError):
            swarm_bench.make("catmouse-continuous-v0", **bad)


def test_scene_export_loads_in_plain_mujoco(tmp_path):
    import mujoco

    from swarm_bench.envs.catmouse_continuous import scene

    out = tmp_path / "scene.xml"
    assert scene.main(["--out", str(out), "n_cats=3", "n_mice=2"]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert (m.njnt, m.nu) == (2 * (3 + 2), 2 * 3)  # two slide joints per body, motors on cats
    assert m.jnt_limited.sum() == 0  # walls are not joint limits
