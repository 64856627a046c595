"""The belief wrapper on the real tasks: contract, jit/vmap, communication helps."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.belief import make_belief_env
from swarm_bench.belief.wrapper import BeliefEnvState
from swarm_bench.core.types import Env
from swarm_bench.core.wrappers import AutoReset, Batched


def _rollout(env, key, steps):
    """Random actions from a fixed key stream; returns per-step states and timesteps."""
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    k0, ka = jax.random.split(key)
    st, ts = reset(k0)
    out = [(st, ts)]
    for k in jax.random.split(ka, steps):
        a = jax.random.randint(k, (env.num_agents,), 0, env.action_space.n)
        st, ts = step(st, a)
        out.append((st, ts))
    return out


def test_catmouse_grid_contract():
    env = swarm_bench.make("catmouse-grid-v0", belief=True)
    inner = env.unwrapped
    assert isinstance(env, Env) and env.action_space == inner.action_space
    assert env.observation_space.shape == (inner.observation_space.shape[0] + env.feature_size,)
    st, ts = jax.jit(env.reset)(jax.random.key(0))
    assert isinstance(st, BeliefEnvState) and int(st.t) == 0
    _, ts_in = jax.jit(inner.reset)(jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(ts.obs[:, : inner.observation_space.shape[0]]),
                                  np.asarray(ts_in.obs))
    for k in ("belief_error", "belief_nll", "belief_calibration"):
        assert ts.info[k].shape == (env.num_agents,)
    np.testing.assert_array_equal(np.asarray(jax.jit(env.global_state)(st)),
                                  np.asarray(jax.jit(inner.global_state)(st.inner)))
    st2, ts2 = jax.jit(env.step)(st, jnp.zeros((env.num_agents,), jnp.int32))
    assert int(st2.t) == 1 and ts2.obs.shape == (env.num_agents, env.observation_space.shape[0])
    kd = lambda k: np.asarray(jax.random.key_data(k))
    assert not np.array_equal(kd(st2.key), kd(st.key))
    # Batched + auto-reset compose (vmap, static shapes).
    benv = Batched(AutoReset(env), 3)
    bst, bts = jax.jit(benv.reset)(jax.random.key(1))
    bst, bts = jax.jit(benv.step)(bst, jnp.zeros((3, env.num_agents), jnp.int32))
    assert bts.obs.shape == (3, env.num_agents, env.observation_space.shape[0])
    assert bts.info["belief_error"].shape == (3, env.num_agents)
    probs = bst.inner.belief.b.prob
    np.testing.assert_allclose(np.asarray(jnp.sum(probs, -1)), 1.0, atol=1e-5)


def test_communication_lowers_team_belief_error_on_same_trajectories():
    kw = dict(grid_size=6, n_cats=3, n_mice=4, obs_radius=1, max_steps=200)
    with_comm = swarm_bench.make("catmouse-grid-v0", belief=True, comm_radius=6, **kw)
    without = swarm_bench.make("catmouse-grid-v0", belief=True, comm_radius=-1, **kw)
    a = _rollout(with_comm, jax.random.key(3), 30)
    b = _rollout(without, jax.random.key(3), 30)
    for (sa, _), (sb, _) in zip(a, b, strict=True):   # identical trajectories: comm does not change dynamics
        np.testing.assert_array_equal(np.asarray(sa.inner.cat_pos), np.asarray(sb.inner.cat_pos))
        np.testing.assert_array_equal(np.asarray(sa.inner.mouse_pos), np.asarray(sb.inner.mouse_pos))
    err_a = np.mean([np.asarray(ts.info["belief_error"]) for _, ts in a[1:]])
    err_b = np.mean([np.asarray(ts.info["belief_error"]) for _, ts in b[1:]])
    assert err_a < 0.9 * err_b
    nll_a = np.mean([np.asarray(ts.info["belief_nll"]) for _, ts in a[1:]])
    nll_b = np.mean([np.asarray(ts.info["belief_nll"]) for _, ts in b[1:]])
    assert nll_a < nll_b


def test_lumberjacks_value_map_and_static_trees():
    env = swarm_bench.make("lumberjacks-grid-v0", belief=True, grid_size=5, n_trees=4)
    assert env.target_moves == 1 and env.agent_moves == 5 and env.track_values
    assert env.feature_size == (env.num_agents - 1 + 2) * (2 * 4 + 1) ** 2
    roll = _rollout(env, jax.random.key(0), 8)
    st, ts = roll[-1]
    view = env.locality_view(st)
    b = st.belief.b
    n = env.num_agents
    # A tree any agent has seen is known exactly (one-hot, value known) until it is cut.
    seen_once = np.zeros((n, view.target_pos.shape[0]), bool)
    for s, _ in roll:
        v = env.locality_view(s)
        d = np.max(np.abs(np.asarray(v.agent_pos)[:, None] - np.asarray(v.target_pos)[None]), -1)
        seen_once |= (d <= env.obs_radius) & np.asarray(v.target_active)[None]
    known = np.asarray(b.value_known[:, n:])
    assert np.all(known[seen_once])
    tree_cells = np.asarray(view.target_pos[:, 0] * 5 + view.target_pos[:, 1]).astype(int)
    for i, m in zip(*np.nonzero(seen_once & np.asarray(view.target_active)[None]), strict=True):
        assert float(b.prob[i, n + m, tree_cells[m]]) == pytest.approx(1.0)


def test_continuous_gaussian_belief_on_mjx_task():
    from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous

    inner = CatMouseContinuous()
    env = make_belief_env(inner)
    assert env.kind == "gaussian"
    st, ts = jax.jit(env.reset)(jax.random.key(0))
    step = jax.jit(env.step)
    key = jax.random.key(1)
    for _ in range(6):
        key, k = jax.random.split(key)
        st, ts = step(st, env.greedy_actions(st, k))
    assert ts.obs.shape == (env.num_agents, env.observation_space.shape[0])
    b = st.belief.b
    assert np.all(np.asarray(b.mean) >= 0) and np.all(np.asarray(b.mean) <= env.world_size)
    assert np.all(np.linalg.eigvalsh(np.asarray(b.cov)) > 0)
    n = env.num_agents
    view = env.locality_view(st)
    # Every agent knows itself exactly.
    for i in range(n):
        np.testing.assert_allclose(np.asarray(b.mean[i, i]), np.asarray(view.agent_pos[i]), atol=1e-5)
    assert np.all(np.isfinite(np.asarray(ts.info["belief_nll"])))


def test_rejects_env_without_locality():
    class Bare(Env):
        num_agents = 1

    with pytest.raises(ValueError, match="locality_view"):
        make_belief_env(Bare())



def test_calibrated_option_inflates_what_agents_see_and_refuses_grid_tasks():
    """Same filter, same means; features carry log(k var); the default belief is untouched."""
    from swarm_bench.belief import gaussian
    from swarm_bench.envs.catmouse_continuous.env import CatMouseContinuous

    inner = CatMouseContinuous()
    plain, cal = make_belief_env(inner), make_belief_env(inner, calibrated=True)
    assert (plain.cov_scale, cal.cov_scale) == (1.0, gaussian.CALIBRATED_COV_SCALE)
    (sp, tp), (sc, tc) = jax.jit(plain.reset)(jax.random.key(0)), jax.jit(cal.reset)(jax.random.key(0))
    np.testing.assert_array_equal(np.asarray(sp.belief.b.cov), np.asarray(sc.belief.b.cov))  # filter
    d = plain.inner_obs_size
    fp, fc = np.asarray(tp.obs[:, d:]), np.asarray(tc.obs[:, d:])
    # Per target slot: rel mean (2), log var x, log var y, rho, caught: only the log vars move.
    n = plain.num_agents
    tg = lambda f: f[:, (n - 1) * 5:].reshape(n, -1, 6)  # noqa: E731
    np.testing.assert_allclose(tg(fc)[..., 2:4], tg(fp)[..., 2:4] + np.log(gaussian.CALIBRATED_COV_SCALE),
                               atol=1e-5)
    np.testing.assert_array_equal(tg(fc)[..., [0, 1, 5]], tg(fp)[..., [0, 1, 5]])
    np.testing.assert_allclose(tg(fc)[..., 4], tg(fp)[..., 4], atol=1e-6)  # rho: k cancels up to rounding
    with pytest.raises(ValueError, match="calibrated"):
        make_belief_env(swarm_bench.make("catmouse-grid"), calibrated=True)
