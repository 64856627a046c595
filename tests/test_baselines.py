"""PPO-family baselines: heads, config, checkpoints, determinism and learning.

Most tests use a tiny pure-JAX "guess the sign" env defined here (compiles in seconds):
every agent sees its own random bit and is paid 1 for naming it (discrete) or
``1 - |a - 0.5 s|`` for pointing at ``0.5 s`` with ``s = +-1`` (continuous). A random
policy earns 0.5 per agent-step in the discrete version, a learnt one 1.0. Episodes
terminate by chance (all new bits 1, from step 3 on) or are truncated at 8 steps, so
both end paths run. The learning test on the real ``catmouse-grid`` task
compares IPPO with a uniformly random policy under the shared evaluator.
"""

from __future__ import annotations

import types

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import struct

import swarm_bench
from swarm_bench.baselines import checkpoint
from swarm_bench.baselines import train as T
from swarm_bench.baselines.config import algo_config
from swarm_bench.baselines.networks import dist_entropy, dist_log_prob
from swarm_bench.baselines.policy import make_actor_critic
from swarm_bench.core.types import Env, Timestep


@struct.dataclass
class SignState:
    key: jax.Array
    t: jax.Array
    target: jax.Array  # [A] int32 in {0, 1}


class SignEnv(Env):
    """Guess-your-own-bit toy task (see the module docstring)."""

    def __init__(self, n_agents: int = 2, discrete: bool = True, max_steps: int = 8):
        self.num_agents = n_agents
        self.discrete = discrete
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        if discrete:
            self.action_space = gymnasium.spaces.Discrete(2)
        else:
            self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.global_state_size = n_agents + 1
        self.cfg = types.SimpleNamespace(max_steps=max_steps)
        self.task_id = f"sign-{'discrete' if discrete else 'continuous'}-v0"
        self.config_hash = f"sign{n_agents}{int(discrete)}{max_steps}"

    def _obs(self, s: SignState) -> jax.Array:
        sign = (2 * s.target - 1).astype(jnp.float32)
        tfrac = jnp.full((self.num_agents,), s.t / self.cfg.max_steps, jnp.float32)
        return jnp.stack([sign, tfrac], axis=1)

    def _ts(self, s, reward, term, trunc):
        comm = jnp.zeros((self.num_agents, self.num_agents), bool)
        info = {"comm": comm, "components": jnp.arange(self.num_agents, dtype=jnp.int32)}
        return Timestep(self._obs(s), reward, term, trunc, info)

    def reset(self, key):
        key, k = jax.random.split(key)
        s = SignState(key, jnp.int32(0), jax.random.randint(k, (self.num_agents,), 0, 2))
        return s, self._ts(s, jnp.zeros(self.num_agents), jnp.bool_(False), jnp.bool_(False))

    def step(self, state, actions):
        actions = self.check_actions(actions)
        sign = (2 * state.target - 1).astype(jnp.float32)
        if self.discrete:
            reward = (actions == state.target).astype(jnp.float32)
        else:
            reward = 1.0 - jnp.abs(jnp.clip(actions[:, 0], -1, 1) - 0.5 * sign)
        key, k = jax.random.split(state.key)
        t = state.t + 1
        new = SignState(key, t, jax.random.randint(k, (self.num_agents,), 0, 2))
        # Termination is up to chance (all new bits are 1, from step 3 on), not the agents.
        term = jnp.all(new.target == 1) & (t >= 3)
        trunc = ~term & (t >= self.cfg.max_steps)
        return new, self._ts(new, reward, term, trunc)

    def global_state(self, state):
        return jnp.concatenate([state.target.astype(jnp.float32), state.t[None] / self.cfg.max_steps])


TINY = {"num_envs": 16, "num_steps": 8, "num_minibatches": 2, "update_epochs": 2, "hidden_size": 32,
        "chunk_updates": 5}


#: Settings of the toy learning runs; tests reuse them so the compilation is shared.
LEARN = {"lr": 3e-3, "ent_coef": 0.01}
ENV = SignEnv()


def _train(env, algo, overrides, seeds, updates):
    cfg = algo_config(algo, {**TINY, **overrides})
    setup = T.make_setup(env, algo, cfg, updates * cfg.batch_size)
    state = T.vmapped_init(setup, T.seed_keys(seeds))
    state, metrics = T.vmapped_chunk(setup, state, updates)
    return setup, state, jax.device_get(metrics)


@pytest.mark.parametrize("algo,discrete,overrides", [
    ("ippo", True, {}),
    ("ppo", True, {}),
    ("mappo", False, {"ent_coef_continuous": 0.0, "init_log_std": -1.0}),
])
def test_algorithms_learn_the_toy_task_with_finite_metrics(algo, discrete, overrides):
    env = ENV if discrete else SignEnv(discrete=False)
    _, _, m = _train(env, algo, {**LEARN, **overrides}, [0, 1], 40)
    for name, v in m.items():
        if name not in ("team_return", "episode_length"):  # NaN only when no episode ended
            assert np.all(np.isfinite(v)), name
    assert np.all(m["episodes"] > 0)  # both termination and truncation paths ran
    first, last = m["reward_per_step"][:, :3].mean(), m["reward_per_step"][:, -5:].mean()
    if discrete:  # team reward per step (2 agents): random 1.0, optimal 2.0
        scale = 2.0
        assert first < 0.7 * scale and last > 0.85 * scale, (first, last)
    else:  # per agent, std e^-1: about 0.44 at mean 0, 0.70 at the optimal mean (0.5 * sign)
        assert last > first + 0.3, (first, last)


def test_seeds_differ_and_the_same_key_reproduces():
    setup, a, _ = _train(ENV, "ippo", LEARN, [0, 1], 40)
    _, b, _ = _train(ENV, "ippo", LEARN, [0, 1], 40)
    _, c, _ = _train(ENV, "ippo", LEARN, [1, 0], 40)
    same = jax.tree.map(lambda x, y: bool(jnp.array_equal(x, y)), a.params, b.params)
    assert all(jax.tree.leaves(same))
    w0 = jax.tree.leaves(a.params)
    assert not all(bool(jnp.array_equal(x[0], x[1])) for x in w0)
    # A seed's result does not depend on its position in the vmapped batch.
    swapped = [bool(jnp.allclose(x[0], y[1], atol=1e-6)) for x, y in zip(w0, jax.tree.leaves(c.params),
                                                                         strict=True)]
    assert all(swapped)
    # The pure whole-run function gives the vmapped chunk's result for the same key.
    final, _ = jax.jit(T.make_train(setup))(jax.random.key(0))
    for x, y in zip(jax.tree.leaves(final.params), w0, strict=True):
        np.testing.assert_allclose(x, y[0], atol=1e-6)


def test_centralised_ppo_joint_log_prob_is_the_sum_of_heads():
    env = SignEnv(n_agents=3)
    cfg = algo_config("ppo", {"hidden_size": 8})
    pol = make_actor_critic(env, "ppo", cfg)
    params = pol.init(jax.random.key(0))
    obs, gs = jnp.zeros((3, 2)), jnp.array([1.0, 0.0, 1.0, 0.5])
    logits = pol.actor_out(params, obs, gs)
    assert logits.shape == (3, 2)
    raw, logp = pol.sample(params, obs, gs, jax.random.key(1))
    assert raw.shape == (3,) and logp.shape == (1,)
    want = jnp.sum(jax.nn.log_softmax(logits)[jnp.arange(3), raw])
    np.testing.assert_allclose(logp[0], want, rtol=1e-6)
    assert pol.value(params, obs, gs).shape == (1,)
    assert pol.stream_reward(jnp.array([1.0, 2.0, 3.0])).tolist() == [6.0]


def test_gaussian_head_log_prob_entropy_and_clipped_mode():
    mean, log_std = jnp.array([[0.3, -2.0]]), jnp.array([[np.log(0.5), 0.0]])
    a = jnp.array([[0.8, -1.0]])
    want = sum(-0.5 * ((x - m) / s) ** 2 - np.log(s) - 0.5 * np.log(2 * np.pi)
               for x, m, s in [(0.8, 0.3, 0.5), (-1.0, -2.0, 1.0)])
    np.testing.assert_allclose(dist_log_prob(False, (mean, log_std), a), [want], rtol=1e-5)
    want_h = sum(0.5 * np.log(2 * np.pi * np.e * s * s) for s in (0.5, 1.0))
    np.testing.assert_allclose(dist_entropy(False, (mean, log_std)), [want_h], rtol=1e-5)
    np.testing.assert_allclose(dist_entropy(True, jnp.zeros((1, 4))), [np.log(4)], rtol=1e-6)
    env = SignEnv(discrete=False)
    pol = make_actor_critic(env, "ippo", algo_config("ippo", {"hidden_size": 8, "init_log_std": -1.0}))
    params = pol.init(jax.random.key(0))
    big = jax.tree.map(lambda x: x, params)
    big["actor"]["params"]["Dense_2"]["bias"] = jnp.array([50.0])  # mean far outside [-1, 1]
    act = pol.act(big, jnp.ones((2, 2)), jnp.zeros(3), jax.random.key(0))
    np.testing.assert_allclose(act, jnp.ones((2, 1)))
    assert float(params["actor"]["params"]["log_std"][0, 0]) == -1.0


def test_agent_id_and_independent_parameter_stacks():
    env = SignEnv(n_agents=3)
    shared = make_actor_critic(env, "ippo", algo_config("ippo", {"hidden_size": 8}))
    x = shared.local_inputs(jnp.zeros((3, 2)))
    np.testing.assert_array_equal(x[:, 2:], np.eye(3))
    indep = make_actor_critic(env, "ippo", algo_config("ippo", {"hidden_size": 8, "shared_params": False}))
    p = indep.init(jax.random.key(0))
    assert all(leaf.shape[0] == 3 for leaf in jax.tree.leaves(p))
    assert indep.local_inputs(jnp.zeros((3, 2))).shape == (3, 2)  # no id needed
    # Same observation, different agents -> different logits (own parameters).
    logits = indep.actor_out(p, jnp.ones((3, 2)), jnp.zeros(4))
    assert not jnp.allclose(logits[0], logits[1])
    mappo = make_actor_critic(env, "mappo", algo_config("mappo", {}))
    assert mappo.value(mappo.init(jax.random.key(0)), jnp.zeros((3, 2)), jnp.zeros(4)).shape == (3,)


def test_paper_defaults_and_override_validation():
    for algo in ("ppo", "ippo", "ippo-belief"):
        cfg = algo_config(algo)
        assert cfg.hidden == (128, 128) and cfg.activation == "tanh"
        assert cfg.ent_coef == 0.1 and cfg.clip_eps == 0.2 and cfg.ent_coef_continuous == 0.01
    m = algo_config("mappo")
    assert m.hidden == (64,) and m.ent_coef == 0.1 and m.clip_eps == 0.2 and m.update_epochs == 15
    assert algo_config("ippo", {"lr": "1e-3"}).lr == 1e-3
    with pytest.raises(ValueError, match="lrr"):
        algo_config("ippo", {"lrr": 1})
    with pytest.raises(ValueError, match="divisible"):
        algo_config("ippo", {"num_envs": 3, "num_steps": 3, "num_minibatches": 2})
    with pytest.raises(ValueError, match="out of range"):
        algo_config("ippo", {"clip_eps": -1})
    with pytest.raises(ValueError, match="unknown algorithm"):
        algo_config("dqn")


def test_checkpoint_roundtrip_and_corruption(tmp_path):
    setup, state, _ = _train(ENV, "ippo", LEARN, [0, 1], 40)
    meta = {"update": 40, "task_config_hash": ENV.config_hash}
    path = checkpoint.save_checkpoint(tmp_path, state, meta)
    template = jax.eval_shape(lambda k: T.vmapped_init(setup, k), T.seed_keys([0, 1]))
    back, meta2, _ = checkpoint.load_latest(tmp_path, template)
    assert meta2 == meta
    for x, y in zip(jax.tree.leaves(state), jax.tree.leaves(back), strict=True):
        assert x.dtype == y.dtype
        if jnp.issubdtype(x.dtype, jax.dtypes.prng_key):
            x, y = jax.random.key_data(x), jax.random.key_data(y)
        np.testing.assert_array_equal(x, y)
    # Training on from the restored state equals training on from the original.
    s1, _ = T.vmapped_chunk(setup, state, 40)
    s2, _ = T.vmapped_chunk(setup, back, 40)
    assert checkpoint.state_to_bytes(s1, {}) == checkpoint.state_to_bytes(s2, {})
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt"):
        checkpoint.load_latest(tmp_path, template)
    path.write_bytes(b"not msgpack at all \x00\xff")
    with pytest.raises(ValueError):
        checkpoint.load_latest(tmp_path, template)
    other = jax.eval_shape(lambda k: T.vmapped_init(setup, k), T.seed_keys([0, 1, 2]))
    checkpoint.save_checkpoint(tmp_path, state, {"update": 41})
    with pytest.raises(ValueError, match="shape"):
        checkpoint.load_latest(tmp_path, other)
    with pytest.raises(ValueError, match="no checkpoint"):
        checkpoint.load_latest(tmp_path / "empty", template)


def test_ippo_beats_random_on_catmouse_grid():
    """A few hundred thousand env steps of IPPO (CPU) clearly beat uniform random actions."""
    from swarm_bench import evaluation

    env = swarm_bench.make("catmouse-grid")
    cfg = algo_config("ippo", {"num_envs": 32, "num_steps": 32, "hidden_size": 64, "lr": 1e-3,
                               "update_epochs": 2})
    updates = 100  # 102,400 env steps
    setup = T.make_setup(env, "ippo", cfg, updates * cfg.batch_size)
    state = T.vmapped_init(setup, T.seed_keys([0]))
    state, _ = T.vmapped_chunk(setup, state, updates)
    keys = evaluation.eval_keys(0, 200)
    learnt = evaluation.evaluate(env, setup.policy.act, jax.tree.map(lambda x: x[0], state.params), keys)

    def random_act(params, obs, gs, key):
        return jax.random.randint(key, (env.num_agents,), 0, env.action_space.n)

    rand = evaluation.evaluate(env, random_act, None, keys)
    lr, rr = learnt["team_return"].mean(), rand["team_return"].mean()
    assert lr > rr + 40.0, (lr, rr)
    # Random cats also catch most mice within 50 steps; learnt ones do it much faster.
    assert learnt["episode_length"].mean() < 0.6 * rand["episode_length"].mean()
