"""``ppo-joint``: the paper's centralised PPO with one categorical over the joint actions A^n."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_baselines import SignEnv

import swarm_bench
from swarm_bench.baselines import train as T
from swarm_bench.baselines.config import MAX_JOINT_ACTIONS, algo_config
from swarm_bench.baselines.policy import make_actor_critic
from swarm_bench.cli.train import ALGOS


def inputs(env):
    """A random observation ``[n, obs_dim]`` and global state of ``env``'s shapes (no env step)."""
    k1, k2 = jax.random.split(jax.random.key(7))
    return (jax.random.uniform(k1, (env.num_agents, *env.observation_space.shape)),
            jax.random.uniform(k2, (env.global_state_size,)))


def test_joint_actor_has_one_head_of_a_to_the_n_entries():
    cfg = algo_config("ppo-joint", {"hidden_size": 8})
    for n_cats in (2, 3):
        env = swarm_bench.make("catmouse-grid", n_cats=n_cats)
        pol = make_actor_critic(env, "ppo-joint", cfg)
        # Shapes only: traced, never compiled.
        params = jax.eval_shape(pol.init, jax.random.key(0))
        obs, gs = inputs(env)
        logits = jax.eval_shape(pol.actor_out, params, obs, gs)
        assert pol.head_size == 9 ** n_cats and logits.shape == (1, 9 ** n_cats)
    # Per-agent PPO on the same task has n heads of A entries.
    per_agent = make_actor_critic(env, "ppo", cfg)
    out = jax.eval_shape(per_agent.actor_out, jax.eval_shape(per_agent.init, jax.random.key(0)), obs, gs)
    assert out.shape == (3, 9) and per_agent.head_size == 9
    assert "ppo-joint" in ALGOS


def test_joint_index_codec_is_a_bijection_and_log_prob_is_the_joint_entry():
    env = swarm_bench.make("lumberjacks-grid", n_agents=3)
    pol = make_actor_critic(env, "ppo-joint", algo_config("ppo-joint", {"hidden_size": 8}))
    every = jax.vmap(lambda j: pol.decode_joint(j[None]))(jnp.arange(125))  # [125, 3]
    assert {tuple(a) for a in np.asarray(every)} == {(a, b, c) for a in range(5) for b in range(5)
                                                     for c in range(5)}
    np.testing.assert_array_equal(jax.vmap(pol.encode_joint)(every)[:, 0], np.arange(125))
    np.testing.assert_array_equal(pol.encode_joint(jnp.asarray([1, 0, 2])), [25 + 2])  # agent 0 first
    params = jax.jit(pol.init)(jax.random.key(0))
    obs, gs = inputs(env)
    # Perturb the logits so the check is not about a uniform policy.
    params = jax.tree.map(lambda x: x + 0.3 * jax.random.normal(jax.random.key(5), x.shape), params)
    logits = pol.actor_out(params, obs, gs)[0]
    raw, logp = pol.sample(params, obs, gs, jax.random.key(3))
    assert raw.shape == (3,) and logp.shape == (1,) and np.all((raw >= 0) & (raw < 5))
    j = int(pol.encode_joint(raw)[0])
    np.testing.assert_allclose(logp[0], jax.nn.log_softmax(logits)[j], rtol=1e-5)
    lp, ent = pol.log_prob_entropy(params, obs, gs, raw)
    np.testing.assert_allclose(lp, logp, rtol=1e-6)
    p = jax.nn.softmax(logits)
    np.testing.assert_allclose(ent[0], -jnp.sum(p * jnp.log(p)), rtol=1e-5)
    mode = pol.decode_joint(jnp.argmax(logits)[None])
    np.testing.assert_array_equal(pol.act(params, obs, gs, None), mode)


def test_joint_actor_is_refused_for_continuous_tasks_and_too_many_joint_actions():
    cfg = algo_config("ppo-joint", {"hidden_size": 8})
    with pytest.raises(ValueError, match="ppo-joint needs a discrete action space.*use --algo ppo"):
        make_actor_critic(SignEnv(discrete=False), "ppo-joint", cfg)
    assert MAX_JOINT_ACTIONS == 65536
    make_actor_critic(swarm_bench.make("catmouse-grid", n_cats=5, grid_size=5), "ppo-joint", cfg)  # 59,049
    with pytest.raises(ValueError, match=r"9\^6 = 531441 joint actions exceed the limit of 65536"):
        make_actor_critic(swarm_bench.make("catmouse-grid", n_cats=6, grid_size=5), "ppo-joint", cfg)


def test_ppo_joint_learns_catmouse_grid():
    env = swarm_bench.make("catmouse-grid")
    cfg = algo_config("ppo-joint", {"num_envs": 32, "num_steps": 16, "hidden_size": 64, "lr": 3e-3,
                                    "update_epochs": 2, "num_minibatches": 2})
    updates = 100  # 51,200 env steps
    setup = T.make_setup(env, "ppo-joint", cfg, updates * cfg.batch_size)
    state = T.vmapped_init(setup, T.seed_keys([0]))
    _, m = T.vmapped_chunk(setup, state, updates)
    m = jax.device_get(m)
    first, last = np.nanmean(m["team_return"][0, :5]), np.nanmean(m["team_return"][0, -10:])
    # About -9 -> +27 on this seed; a random team earns about -25 (task card).
    assert last > first + 20.0 and last > 10.0, (first, last)
    assert np.nanmean(m["episode_length"][0, -10:]) < 0.75 * np.nanmean(m["episode_length"][0, :5])
