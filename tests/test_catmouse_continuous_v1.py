"""Tests of catmouse-continuous-v1 (MuJoCo contacts, MJX's JAX implementation on CPU).

Task rules on hand-built states: walls, cats, mice and obstacles block bodies through the
contact solver; a boxed-in mouse stays stuck; obstacle features appear only within the radius;
spawns never overlap. One compiled env serves the module (MJX compiles slowly on CPU); batches
stay <= 16 (MJX with contacts once hung on a 2-core CPU at batch >= 1024).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_catmouse_continuous import hand_state  # v0's hand-built states (same qpos layout)

import swarm_bench
from swarm_bench.core.wrappers import AutoReset, Batched
from swarm_bench.envs.catmouse_continuous.contact import CatMouseContactState, resolve_impl
from swarm_bench.envs.catmouse_continuous.soundness import measure

R_CAT, R_MOUSE = 0.1, 0.075
TOL = 0.2 * R_MOUSE          # the task's soundness bar: 20% of the smaller radius


@pytest.fixture(scope="module")
def env():
    # catch_radius 0.18: just above the radii sum (0.175) and below the ~0.185 at which the
    # contact margin holds touching bodies, so pushing cats can box a mouse without catching it.
    e = swarm_bench.make("catmouse-continuous-v1", n_cats=3, n_mice=2, n_obstacles=2, obstacle_features=2,
                         catch_radius=0.18, max_steps=50, impl="jax")
    return e, jax.jit(e.step), jax.jit(e.reset)


def state_of(env, cats, mice_pos, obstacles=None, cat_vel=None):
    """v0's hand-built state plus a zero warm start and obstacles; unlisted obstacles are parked
    in a far corner (radius 0.15)."""
    base = hand_state(env, cats, mice_pos, cat_vel)
    obst = np.array([[3.7, 3.7 - 0.4 * k, 0.15] for k in range(env.n_obstacles)]).reshape(-1, 3)
    if obstacles is not None:
        obst[: len(obstacles)] = obstacles
    return CatMouseContactState(base.key, base.t, base.qpos, base.qvel, jnp.zeros_like(base.qpos),
                                jnp.asarray(obst, jnp.float32), base.heading, base.caught)


def run(step, state, actions, steps):
    out = []
    for _ in range(steps):
        state, ts = step(state, jnp.asarray(actions, jnp.float32))
        out.append(np.asarray(state.qpos).reshape(-1, 2))
    return state, ts, np.stack(out)


FAR_MICE = [[3.0, 0.5], [3.4, 0.5]]          # far from every cat, below the parked obstacles


def test_cat_driven_into_wall_cannot_pass_it(env):
    env, step, _ = env
    s = state_of(env, [[0.4, 2.0], [2.0, 0.4], [1.0, 1.0]], FAR_MICE)
    s, _, traj = run(step, s, [[-1.0, 0.0], [0.0, -1.0], [0.0, 0.0]], 25)
    assert traj[:, 0, 0].min() >= R_CAT - TOL and traj[:, 1, 1].min() >= R_CAT - TOL
    # It got there (moved 0.3 m) and rests in contact, not somewhere short of the wall.
    assert traj[-1, 0, 0] < R_CAT + 0.02 and traj[-1, 1, 1] < R_CAT + 0.02
    # Tangential motion is free (frictionless contact): a cat sliding along a wall keeps moving.
    s, _, traj = run(step, s, [[-0.3, 1.0], [0.0, 0.0], [0.0, 0.0]], 5)
    assert traj[-1, 0, 1] > 2.2 and traj[:, 0, 0].min() >= R_CAT - TOL


def test_fastest_bodies_into_walls_stay_within_the_bar(env):
    """Tunnelling: a contact acts only inside the contact margin, so a body moves speed x dt into
    a wall before it is pushed back; arriving in a control step's last substep leaves that depth
    in the state the step returns. Each body's approach at its top speed (cats 1 m/s, mice
    1.5 m/s: flee speed), toward four different walls at once, from 12 start offsets spanning
    one control step; no returned state may have a body past the bar (at 4 substeps the mouse
    sinks ~27 mm, MuJoCo's C engine agrees)."""
    env, step, _ = env
    c = env.cfg
    worst = 0.0
    for ph in np.linspace(0.0, 1.0, 12):
        gap = lambda r, v: r + c.contact_margin + ph * v * c.control_dt + 1e-4  # noqa: E731,B023
        # Cats 0 and 1 drive into the left and bottom walls; cat 2 chases mouse 0, which flees
        # straight at the top wall (its servo keeps asking for 1.5 m/s until it touches).
        top = c.arena_size - gap(R_MOUSE, 1.5)
        cats = [[gap(R_CAT, 1.0), 2.0], [2.0, gap(R_CAT, 1.0)], [2.8, top - 0.45]]
        s = state_of(env, cats, [[2.8, top], [3.6, 0.6]], cat_vel=[[-1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
        s = s.replace(qvel=s.qvel.at[6:8].set(jnp.array([0.0, 1.5])))
        _, _, traj = run(step, s, [[-1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], 3)
        r = np.array([R_CAT] * 3 + [R_MOUSE] * 2)[None, :, None]
        worst = max(worst, float(np.max(np.maximum(r - traj, traj + r - c.arena_size))))
    assert worst <= TOL, f"a body sank {1e3 * worst:.1f} mm into a wall (bar {1e3 * TOL:.1f} mm)"
    assert worst > 0.0                    # they did reach the walls (the test is not vacuous)


def test_substeps_that_let_bodies_tunnel_are_refused():
    with pytest.raises(ValueError, match=r"raise substeps to >= 6"):
        swarm_bench.make("catmouse-continuous-v1", substeps=4)
    # Slower bodies need fewer substeps; the opt-out exists for measuring unsound settings.
    assert swarm_bench.make("catmouse-continuous-v1", substeps=4, mouse_speed=1.0, mouse_wander_speed=0.5,
                            impl="jax").cfg.substeps == 4
    assert swarm_bench.make("catmouse-continuous-v1", substeps=2, allow_tunnelling=True,
                            impl="jax").cfg.substeps == 2


def test_cats_collide_with_each_other(env):
    env, step, _ = env
    s = state_of(env, [[1.0, 2.0], [1.6, 2.0], [0.5, 0.5]], FAR_MICE)
    _, _, traj = run(step, s, [[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]], 20)
    gap = np.linalg.norm(traj[:, 0] - traj[:, 1], axis=-1)
    assert gap.min() >= 2 * R_CAT - TOL
    assert gap[-1] < 2 * R_CAT + 0.02          # they met and push against each other


def test_boxed_mouse_is_stuck_and_pushing_cats_cannot_overlap_it(env):
    env, step, _ = env
    # Mouse 0 in the lower-left corner; cats 0 and 1 close it in along both walls, cat 2 on the
    # diagonal; all push toward the corner at full force while the mouse flees at 1.5 m/s.
    corner = [R_MOUSE + 0.02, R_MOUSE + 0.02]
    cats = [[0.38, 0.1], [0.1, 0.38], [0.33, 0.33]]
    s = state_of(env, cats, [corner, [3.4, 0.5]])
    to_corner = np.asarray(corner) - np.asarray(cats)
    a = to_corner / np.linalg.norm(to_corner, axis=1, keepdims=True)
    _, ts, traj = run(step, s, a, 30)
    mouse = traj[:, 3]
    assert np.abs(mouse - corner).max() < 0.05          # stuck in its pocket
    d = np.linalg.norm(traj[:, :3] - traj[:, 3:4], axis=-1)
    assert d.min() >= R_CAT + R_MOUSE - TOL             # cats push but do not sink into it
    assert not bool(ts.info["caught"][0])              # held off at contact, outside 0.18 m


def test_wandering_mouse_is_stopped_by_the_wall(env):
    env, step, _ = env
    # Mouse 0 wanders (no cat within its sense radius) straight at x = 0: its servo pushes with
    # bounded force, the wall contact holds it (v0 needed a clamp for this).
    s = state_of(env, [[2.0, 3.0], [2.5, 3.0], [3.0, 3.0]], [[0.2, 0.5], [3.4, 0.5]])
    s = s.replace(heading=jnp.array([np.pi, 0.0], jnp.float32))     # mouse 0 heads into x = 0
    _, _, traj = run(step, s, np.zeros((3, 2)), 15)
    assert traj[:, 3, 0].min() >= R_MOUSE - TOL


def test_obstacle_blocks_bodies_and_is_never_entered(env):
    env, step, _ = env
    s = state_of(env, [[2.6, 2.0], [2.0, 1.3], [0.5, 0.5]], FAR_MICE, obstacles=[[2.0, 2.0, 0.25]])
    s, _, traj = run(step, s, [[-1.0, 0.0], [0.0, 1.0], [0.0, 0.0]], 25)
    pen = env.penetration(s)
    for i in (0, 1):
        h = np.linalg.norm(traj[:, i] - [2.0, 2.0], axis=-1)
        assert h.min() > 0.25 + R_CAT - TOL            # kept outside footprint + own radius
        assert h[-1] < 0.25 + R_CAT + 0.08             # it reached the obstacle
    assert float(pen["obstacle"].max()) < TOL and not bool(pen["inside"].any())


def test_obstacle_features_only_within_radius_nearest_first(env):
    env, _, _ = env
    # Cat 0 at (1, 1): obstacle A edge 0.9 m away (seen), B edge 1.1 m away (not seen);
    # cat 1 sees both, nearest (B) first.
    cats = [[1.0, 1.0], [2.7, 1.0], [0.3, 3.5]]
    obst = [[2.1, 1.0, 0.2], [3.3, 1.0, 0.2]]
    s = state_of(env, cats, FAR_MICE, obstacles=obst)
    obs = np.asarray(env._get_obs(s))
    feat = obs[:, -8:].reshape(3, 2, 4)               # (rel x, rel y, radius, seen) / obs_radius
    np.testing.assert_allclose(feat[0, 0], [1.1, 0.0, 0.2, 1.0], atol=1e-5)
    np.testing.assert_array_equal(feat[0, 1], 0.0)
    np.testing.assert_allclose(feat[1, 0], [0.6, 0.0, 0.2, 1.0], atol=1e-5)
    np.testing.assert_allclose(feat[1, 1], [-0.6, 0.0, 0.2, 1.0], atol=1e-5)
    np.testing.assert_array_equal(feat[2], 0.0)
    assert obs.shape == (3, env.obs_dim)


@pytest.fixture(scope="module")
def spawned(env):
    """16 episodes reset from seeded keys: one compiled batched reset for the tests below."""
    env, _, reset = env
    keys = jax.random.split(jax.random.key(3), 16)
    return keys, *jax.vmap(reset)(keys)


def test_reset_spawns_clear_and_draws_obstacles_per_episode(env, spawned):
    env, _, reset = env
    keys, s, ts = spawned
    pen = jax.vmap(env.penetration)(s)
    for name in ("body", "wall", "obstacle"):
        assert float(pen[name].max()) == 0.0
    assert not bool(pen["inside"].any())
    rho = np.asarray(s.obstacles[..., 2])
    assert rho.min() >= 0.15 and rho.max() <= 0.3 and np.unique(rho.round(4)).size == rho.size
    p = np.asarray(s.qpos).reshape(16, -1, 2)
    d = np.linalg.norm(p[:, :3, None] - p[:, None, 3:], axis=-1)
    assert d.min() >= 2 * 0.18                          # mice start 2 catch radii from every cat
    s2, _ = jax.vmap(reset)(keys)                       # same keys, same episodes
    np.testing.assert_array_equal(np.asarray(s2.obstacles), np.asarray(s.obstacles))
    assert ts.obs.shape == (16, 3, env.obs_dim)


def test_step_rebuilds_mujoco_state_exactly(env, spawned):
    """The state carries all MuJoCo needs: stepping a persistent mjx.Data gives the same.

    The start is episode 5 of ``spawned`` (the batched reset another test compiles) instead of
    a reset of its own, which compiled the unbatched reset for this test alone. Checked once
    (2026-12-22, code broken through a throwaway plugin, never committed): it fails when the
    step does not carry ``qvel`` into the rebuilt ``mjx.Data``. Neither this nor the earlier
    version (own reset of key 5) fails when the rebuild drops the warm start (MJX's solver
    converges to within atol without it) or leaves the obstacles at the template's positions
    (no body reaches one in 8 steps): those need a test of their own."""
    env, step, _ = env
    s = jax.tree.map(lambda x: x[5], spawned[1])
    a = jnp.tile(jnp.array([[1.0, 0.3]]), (3, 1))
    from swarm_bench._mjx import mjx
    d = env._data0.replace(qpos=s.qpos, qvel=s.qvel, mocap_pos=env.mocap_pos(s))
    mstep = jax.jit(lambda d, u: jax.lax.fori_loop(0, env.cfg.substeps, lambda _, x: mjx.step(
        env.mjx_model, x.replace(ctrl=u)), d))
    for _ in range(8):
        s_prev = s
        s, _ = step(s, a)
        ctrl = jnp.concatenate([env._force(a), _mouse_ctrl(env, s_prev)])
        d = mstep(d, ctrl)
        np.testing.assert_allclose(np.asarray(d.qpos), np.asarray(s.qpos), atol=1e-6)
        np.testing.assert_allclose(np.asarray(d.qvel), np.asarray(s.qvel), atol=1e-5)


def _mouse_ctrl(env, s):
    from swarm_bench.envs.catmouse_continuous import mice
    c, n = env.cfg, env.num_agents
    _, k = jax.random.split(s.key)
    p = s.qpos.reshape(-1, 2)
    v, _, _ = mice.mouse_velocities(k, p[n:], s.heading, ~s.caught, p[:n], env._lo, env._hi,
                                    sense_radius=c.mouse_sense_radius, flee_speed=c.mouse_speed,
                                    wander_speed=c.mouse_wander_speed, flee_noise=c.mouse_flee_noise,
                                    wander_noise=c.mouse_wander_noise)
    return v.reshape(-1)


@pytest.fixture(scope="module")
def duel():
    """1 cat, 1 mouse, no obstacles, the default catch radius 0.2 (cheap to compile)."""
    e = swarm_bench.make("catmouse-continuous-v1", n_cats=1, n_mice=1, n_obstacles=0, impl="jax")
    return e, jax.jit(e.step)


def test_cat_pushing_mouse_into_wall_catches_it_on_contact(duel):
    env, step = duel
    # The mouse sits against the x = 0 wall; the cat, 0.3 m away, drives at it.
    s = state_of(env, [[0.4, 2.0]], [[R_MOUSE + 0.01, 2.0]])
    caught_at = None
    for t in range(15):
        s, ts = step(s, jnp.array([[-1.0, 0.0]]))
        p = np.asarray(s.qpos).reshape(-1, 2)
        assert np.linalg.norm(p[0] - p[1]) >= R_CAT + R_MOUSE - TOL
        if bool(ts.info["caught"][0]):
            caught_at = t
            break
    assert caught_at is not None and bool(ts.terminated)          # the only mouse: episode over
    np.testing.assert_allclose(np.asarray(ts.reward), [10 - 0.1], atol=1e-6)
    assert ts.info["comm"].shape == (1, 1) and ts.info["components"].shape == (1,)


def test_nonfinite_physics_terminates_without_committing(duel):
    env, step = duel
    s = state_of(env, [[1.0, 1.0]], [[3.0, 3.0]])
    bad = s.replace(qvel=s.qvel.at[0].set(jnp.nan))
    s3, ts3 = step(bad, jnp.zeros((1, 2)))
    assert bool(ts3.terminated) and int(ts3.info["nonfinite"]) > 0
    np.testing.assert_array_equal(np.asarray(s3.qpos), np.asarray(bad.qpos))   # step not committed
    np.testing.assert_array_equal(np.asarray(s3.qvel), 0.0)
    assert np.isfinite(np.asarray(ts3.obs)).all()


def test_belief_wrapper_tracks_a_seen_mouse(duel):
    """IPPO with Belief runs on v1: the belief of a mouse the cat sees sits on the mouse."""
    from swarm_bench.belief.wrapper import make_belief_env
    env, _ = duel
    benv = make_belief_env(env)
    s, ts = jax.jit(benv.reset)(jax.random.key(0))
    inner = state_of(env, [[1.0, 1.0]], [[1.5, 1.0]])      # mouse 0.5 m away: seen
    s = s.replace(inner=inner)
    s, ts = jax.jit(benv.step)(s, jnp.zeros((1, 2)))
    assert ts.obs.shape == (1, benv.observation_space.shape[0]) and np.isfinite(np.asarray(ts.obs)).all()
    assert float(ts.info["belief_error"][0]) < 0.2            # metres from the true mouse


def test_autoreset_batched_scan_carries_real_values(env):
    """Batched(AutoReset) inside a jitted scan; values carried (never stacked) are non-trivial."""
    env, _, _ = env
    benv = Batched(AutoReset(env), 4)
    state, _ = jax.jit(benv.reset)(jax.random.key(1))

    @jax.jit
    def roll(state, key):
        def body(c, k):
            s, moved, rew, dones = c
            a = jax.random.uniform(k, (4, 3, 2), minval=-1.0, maxval=1.0)
            s2, ts = benv.step(s, a)
            moved = moved + jnp.sum(jnp.abs(ts.obs[..., :2]))
            return (s2, moved, rew + jnp.sum(ts.reward), dones + jnp.sum(ts.done)), None
        (s, moved, rew, dones), _ = jax.lax.scan(body, (state, 0.0, 0.0, 0), jax.random.split(key, 60))
        return moved, rew, dones

    moved, rew, dones = roll(state, jax.random.key(2))
    assert float(moved) > 0 and float(rew) < 0
    assert int(dones) >= 4                               # max_steps=50 < 60: every env reset once


def test_soundness_bar_under_bang_bang_actions(env):
    env, _, _ = env
    out = measure(env, "bang", batch=8, steps=60)
    assert out["body_p999"] <= TOL and out["wall_p999"] <= TOL and out["obstacle_p999"] <= TOL
    assert out["inside_or_outside"] == 0
    # Kinetic energy stays at the scale of bodies at top speed (3 cats at 1 m/s + mice at 1.5 m/s).
    assert out["max_kinetic_energy"] < 2 * (3 * 0.5 * 1.0 + 2 * 0.5 * 0.5 * 1.5 ** 2)


def test_config_rules_and_impl_errors():
    with pytest.raises(ValueError, match="catch_radius=0.17 must exceed cat_radius"):
        swarm_bench.make("catmouse-continuous-v1", catch_radius=0.17)
    with pytest.raises(ValueError, match="too crowded"):
        swarm_bench.make("catmouse-continuous-v1", n_cats=64, n_mice=32)
    with pytest.raises(ValueError, match="obstacle_min_radius"):
        swarm_bench.make("catmouse-continuous-v1", obstacle_min_radius=0.5)
    with pytest.raises(ValueError, match="impl"):
        swarm_bench.make("catmouse-continuous-v1", impl="cuda")
    if jax.default_backend() == "cpu":
        assert resolve_impl("auto") == "jax"
        with pytest.raises(ValueError, match="impl='warp' needs an NVIDIA GPU"):
            resolve_impl("warp")


def test_family_name_keeps_v0_while_v1_is_preview():
    assert swarm_bench.make("catmouse-continuous").task_id == "catmouse-continuous-v0"
    assert "catmouse-continuous-v1" in swarm_bench.task_ids()
