"""JaxMARL adapter: the MultiAgentEnv contract, JaxMARL's own LogWrapper, and IPPO learning.

Needs ``jaxmarl==0.2.0`` (installed with ``--no-deps``) and ``jaxtyping``: the test
environment has them, so a missing one fails here rather than skipping.

JaxMARL's ``LogWrapper`` lives in ``jaxmarl/wrappers/baselines.py``, whose imports pull in
gymnax, safetensors and the Overcooked-v2 env (and through it matplotlib, imageio, SMAX);
:func:`jaxmarl_log_wrapper` runs that file's own ``JaxMARLWrapper``/``LogEnvState``/
``LogWrapper`` source, with its jaxmarl imports resolved module by module and the imports
only its other classes use left out.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import subprocess
import sys
import types
from pathlib import Path

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import swarm_bench
from swarm_bench import jaxmarl as sbj
from swarm_bench.compat import import_skipping_inits

# Discrete and Box actions (the adapter is task-agnostic; lumberjacks runs under LogWrapper).
TASKS = ["catmouse-grid-v0", "catmouse-continuous-v0"]
SHORT = 5
mae, jspaces = sbj.jaxmarl_modules()


@functools.cache
def jaxmarl_log_wrapper():
    """JaxMARL's ``LogWrapper`` class, from its own source (module docstring)."""
    root = Path(importlib.util.find_spec("jaxmarl").submodule_search_locations[0])
    path = root / "wrappers" / "baselines.py"
    tree = ast.parse(path.read_text())
    # A module of its own (dataclasses look their class's module up in sys.modules); not
    # named jaxmarl.wrappers.baselines, which it is only a part of.
    module_obj = types.ModuleType("jaxmarl_baselines_log_wrapper")
    sys.modules[module_obj.__name__] = module_obj
    ns = module_obj.__dict__
    body = []
    for node in tree.body:
        module = getattr(node, "module", None) or ""
        if module in ("jaxmarl.environments.multi_agent_env", "jaxmarl.environments.spaces"):
            mod = import_skipping_inits(module, sbj.INSTALL_HINT)
            ns.update({a.asname or a.name: getattr(mod, a.name) for a in node.names})
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            # gymnax, safetensors and Overcooked-v2 serve only the file's other classes.
            if not module.startswith(("gymnax", "safetensors", "jaxmarl.")):
                body.append(node)
        elif isinstance(node, ast.ClassDef) and node.name in {"JaxMARLWrapper", "LogEnvState", "LogWrapper"}:
            body.append(node)
    exec(compile(ast.Module(body=body, type_ignores=[]), str(path), "exec"), ns)  # noqa: S102
    return ns["LogWrapper"]


@pytest.mark.parametrize("missing", ["jaxmarl", "jaxtyping"])
def test_module_imports_without_jaxmarl_and_make_names_the_fix(missing):
    code = (
        "import sys\n"
        "class Block:  # as if the package were not installed\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] == {missing!r}: raise ModuleNotFoundError(name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import swarm_bench.jaxmarl as m\n"
        "try:\n"
        "    m.make('catmouse-grid-v0')\n"
        "except ImportError as e:\n"
        "    print(str(e))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    assert "\n" not in line and line.startswith(sbj.INSTALL_HINT)
    assert "pip install --no-deps jaxmarl==0.2.0 jaxtyping" in line
    assert missing in line.removeprefix(sbj.INSTALL_HINT)  # and what was missing


def test_jaxmarl_package_is_not_shadowed():
    """The placeholders used to skip jaxmarl's __init__ are gone after import."""
    sbj.make("catmouse-grid-v0")
    assert "jaxmarl" not in sys.modules and "jaxmarl.environments" not in sys.modules
    assert "jaxmarl.environments.multi_agent_env" in sys.modules


@pytest.mark.parametrize("task_id", TASKS)
def test_contract_matches_the_functional_env(task_id):
    env = sbj.make(task_id, max_steps=SHORT)
    fenv = swarm_bench.make(task_id, max_steps=SHORT)
    n = fenv.num_agents
    assert isinstance(env, mae.MultiAgentEnv) and isinstance(env, sbj.SwarmJaxMARLEnv)
    assert env.num_agents == n and env.agents == [f"agent_{i}" for i in range(n)]
    assert env.agent_classes == {"agent": env.agents}
    for a in env.agents:
        obs_space, act_space = env.observation_space(a), env.action_space(a)
        assert isinstance(obs_space, jspaces.Box)
        np.testing.assert_array_equal(obs_space.low, fenv.observation_space.low)
        np.testing.assert_array_equal(obs_space.high, fenv.observation_space.high)
        if fenv.discrete_actions:
            assert isinstance(act_space, jspaces.Discrete) and act_space.n == fenv.action_space.n
        else:
            assert isinstance(act_space, jspaces.Box) and act_space.shape == fenv.action_space.shape

    key = jax.random.key(3)
    obs, state = env.reset(key)
    fstate, fts = jax.jit(fenv.reset)(key)
    assert list(obs) == env.agents
    np.testing.assert_array_equal(np.stack([obs[a] for a in env.agents]), fts.obs)
    avail = env.get_avail_actions(state)
    assert set(avail) == set(env.agents) and avail["agent_0"].dtype == jnp.bool_ and avail["agent_0"].all()
    np.testing.assert_array_equal(env.get_global_state(state), fenv.global_state(fstate))

    step, fstep = jax.jit(env.step), jax.jit(fenv.step)
    rng = np.random.default_rng(0)
    for t in range(SHORT):
        space = env.action_space("agent_0")
        keys = jax.random.split(jax.random.key(100 + t), n)
        actions = {a: space.sample(k) for a, k in zip(env.agents, keys, strict=True)}
        assert all(space.contains(actions[a]) for a in env.agents)
        skey = jax.random.key(int(rng.integers(1 << 30)))
        obs, state, rew, dones, infos = step(skey, state, actions)
        fstate, fts = fstep(fstate, jnp.stack([actions[a] for a in env.agents]))
        np.testing.assert_allclose(np.stack([rew[a] for a in env.agents]), fts.reward)
        assert set(dones) == {*env.agents, "__all__"}
        assert all(bool(dones[a]) == bool(dones["__all__"]) for a in env.agents)
        assert bool(dones["__all__"]) == bool(fts.terminated | fts.truncated)
        assert all(np.shape(v) == (n,) for v in infos.values())  # JaxMARL scripts reshape infos
        np.testing.assert_array_equal(infos["terminated"], np.full(n, bool(fts.terminated)))
        stacked = np.stack([obs[a] for a in env.agents])
        if dones["__all__"]:  # JaxMARL's auto-reset: a new episode from the step key's reset half
            r_obs, r_state = env.reset(jax.random.split(skey)[1])
            np.testing.assert_array_equal(stacked, np.stack([r_obs[a] for a in env.agents]))
            assert int(state.step) == 0
            break
        np.testing.assert_array_equal(stacked, fts.obs)
        np.testing.assert_array_equal(state.comm, fts.info["comm"])
        assert int(state.step) == t + 1
    else:
        pytest.fail(f"the episode did not end within max_steps={SHORT}")


def test_jit_vmap_and_bad_actions():
    env = sbj.make("catmouse-grid-v0", max_steps=SHORT)
    batch = 4
    obs, state = jax.vmap(env.reset)(jax.random.split(jax.random.key(0), batch))
    assert obs["agent_1"].shape == (batch, *env.observation_space("agent_1").shape)
    acts = {a: jnp.zeros(batch, jnp.int32) for a in env.agents}
    obs, state, rew, dones, infos = jax.jit(jax.vmap(env.step))(
        jax.random.split(jax.random.key(1), batch), state, acts)
    assert rew["agent_0"].shape == dones["__all__"].shape == (batch,)
    one = jax.tree.map(lambda x: x[0], state)
    # JaxMARL's reset_state: the episode restarts from the given state (get_obs reads it).
    obs0, start = env.reset(jax.random.key(9))
    st = start
    for t in range(SHORT):
        obs, st, _, dones, _ = env.step(jax.random.key(t), st, {a: jnp.int32(0) for a in env.agents},
                                        reset_state=start)
    assert dones["__all__"] and int(st.step) == 0
    for a in env.agents:
        np.testing.assert_array_equal(obs[a], obs0[a])
    auto, _ = env.reset(jax.random.split(jax.random.key(SHORT - 1))[1])  # what it would have been
    assert any((np.asarray(auto[a]) != np.asarray(obs0[a])).any() for a in env.agents)
    with pytest.raises(ValueError, match=r"actions lack agents \['agent_1'\]"):
        env.step(jax.random.key(0), one, {"agent_0": jnp.int32(0)})
    with pytest.raises(ValueError, match=r"stacked actions have shape \(2, 2\), expected \(2,\)"):
        env.step(jax.random.key(0), one, {a: jnp.zeros(2, jnp.int32) for a in env.agents})
    with pytest.raises(ValueError, match="unknown key"):
        sbj.make("catmouse-grid-v0", n_dogs=2)


def test_jaxmarl_log_wrapper_records_episodes():
    env = jaxmarl_log_wrapper()(sbj.make("lumberjacks-grid-v0", max_steps=SHORT))
    assert env.num_agents == 2 and env.agents == ["agent_0", "agent_1"]  # forwarded by JaxMARL's wrapper
    obs, state = env.reset(jax.random.key(0))
    total = np.zeros(env.num_agents)
    for t in range(2 * SHORT):
        acts = {a: jnp.int32((t + i) % 5) for i, a in enumerate(env.agents)}
        obs, state, rew, dones, info = env.step(jax.random.key(t), state, acts)
        total += np.array([rew[a] for a in env.agents])
        if dones["__all__"]:
            assert info["returned_episode"].all()
            np.testing.assert_allclose(info["returned_episode_returns"], total, rtol=1e-6)
            np.testing.assert_array_equal(info["returned_episode_lengths"], t + 1)
            return
    pytest.fail("no episode ended")


# ------------------------------------------------------- JaxMARL-style IPPO (ippo_ff)
class ActorCritic(nn.Module):
    """Shared-parameter actor-critic over one agent's observation."""

    n_actions: int

    @nn.compact
    def __call__(self, x):
        h = nn.tanh(nn.Dense(64)(x))
        h = nn.tanh(nn.Dense(64)(h))
        logits = nn.Dense(self.n_actions, kernel_init=nn.initializers.orthogonal(0.01))(h)
        value = nn.Dense(1)(nn.tanh(nn.Dense(64)(x)))
        return logits, value[..., 0]


def batchify(x: dict, agents, num_actors: int):
    return jnp.stack([x[a] for a in agents]).reshape((num_actors, -1))


def unbatchify(x, agents, num_envs: int):
    x = x.reshape((len(agents), num_envs))
    return {a: x[i] for i, a in enumerate(agents)}


def make_train(env, num_envs=32, num_steps=16, updates=50, epochs=4, minibatches=4, lr=2.5e-3,
               gamma=0.95, lam=0.9, clip=0.2, ent=0.01):
    """ippo_ff in JaxMARL's style: LogWrapper, batchify/unbatchify, vmapped env, one jit."""
    env = jaxmarl_log_wrapper()(env)
    agents, n_act = env.agents, env.action_space(env.agents[0]).n
    actors = env.num_agents * num_envs
    net = ActorCritic(n_act)
    tx = optax.chain(optax.clip_by_global_norm(0.5), optax.adam(lr))

    def policy_return(params, key, episodes_key):
        """Mean team return of one episode per env with ``params`` (sampled actions)."""
        obs, state = jax.vmap(env.reset)(jax.random.split(episodes_key, num_envs))

        def body(carry, k):
            obs, state, done_before, ret = carry
            k_act, k_env = jax.random.split(k)
            logits, _ = net.apply(params, batchify(obs, agents, actors))
            a = unbatchify(jax.random.categorical(k_act, logits), agents, num_envs)
            obs, state, rew, dones, _ = jax.vmap(env.step)(jax.random.split(k_env, num_envs), state, a)
            ret = ret + jnp.where(done_before, 0.0, sum(rew.values()))
            return (obs, state, done_before | dones["__all__"], ret), None

        init = (obs, state, jnp.zeros(num_envs, bool), jnp.zeros(num_envs))
        (_, _, _, ret), _ = jax.lax.scan(body, init, jax.random.split(key, env.env.cfg.max_steps))
        return ret.mean()

    def train(key):
        k_init, k_reset, key = jax.random.split(key, 3)
        params = net.init(k_init, jnp.zeros(env.observation_space(agents[0]).shape))
        opt = tx.init(params)
        obs, state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))

        def env_step(carry, k):
            params, obs, state = carry
            k_act, k_env = jax.random.split(k)
            ob = batchify(obs, agents, actors)
            logits, value = net.apply(params, ob)
            action = jax.random.categorical(k_act, logits)
            logp = jax.nn.log_softmax(logits)[jnp.arange(actors), action]
            obs2, state, rew, dones, info = jax.vmap(env.step)(
                jax.random.split(k_env, num_envs), state, unbatchify(action, agents, num_envs))
            info = jax.tree.map(lambda x: x.reshape((actors,)), info)
            tr = (ob, action, logp, value, batchify(rew, agents, actors)[:, 0],
                  batchify(dones, agents, actors)[:, 0], info)
            return (params, obs2, state), tr

        def update(carry, k):
            params, opt, obs, state = carry
            k_roll, k_perm = jax.random.split(k)
            (params, obs, state), (ob, act, logp, val, rew, done, info) = jax.lax.scan(
                env_step, (params, obs, state), jax.random.split(k_roll, num_steps))
            _, last_val = net.apply(params, batchify(obs, agents, actors))

            def gae(carry, x):
                adv, next_val = carry
                r, v, d = x
                delta = r + gamma * next_val * (1 - d) - v
                adv = delta + gamma * lam * (1 - d) * adv
                return (adv, v), adv

            _, adv = jax.lax.scan(gae, (jnp.zeros_like(last_val), last_val), (rew, val, done), reverse=True)
            targets = adv + val
            data = jax.tree.map(lambda x: x.reshape((num_steps * actors,) + x.shape[2:]),
                                (ob, act, logp, adv, targets))

            def loss_fn(p, ob, act, old_logp, adv, tgt):
                logits, v = net.apply(p, ob)
                logp_all = jax.nn.log_softmax(logits)
                lp = logp_all[jnp.arange(act.shape[0]), act]
                ratio = jnp.exp(lp - old_logp)
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - clip, 1 + clip) * adv).mean()
                entropy = -(jnp.exp(logp_all) * logp_all).sum(-1).mean()
                return pg + 0.5 * ((v - tgt) ** 2).mean() - ent * entropy

            def epoch(carry, k):
                params, opt = carry
                perm = jax.random.permutation(k, num_steps * actors).reshape((minibatches, -1))

                def mb(carry, idx):
                    params, opt = carry
                    grads = jax.grad(loss_fn)(params, *jax.tree.map(lambda x: x[idx], data))
                    upd, opt = tx.update(grads, opt)
                    return (optax.apply_updates(params, upd), opt), None

                return jax.lax.scan(mb, (params, opt), perm)[0], None

            (params, opt), _ = jax.lax.scan(epoch, (params, opt), jax.random.split(k_perm, epochs))
            return (params, opt, obs, state), info["returned_episode_returns"].mean()

        init_params = params
        (params, *_), _ = jax.lax.scan(update, (params, opt, obs, state), jax.random.split(key, updates))
        return init_params, params

    return jax.jit(train), jax.jit(policy_return)


def test_ippo_learns_catmouse_grid():
    env = sbj.make("catmouse-grid-v0", grid_size=3, n_cats=2, n_mice=2, max_steps=20)
    train, policy_return = make_train(env)
    init_params, params = train(jax.random.key(0))
    eval_key = jax.random.key(123)  # the same episodes for both policies
    before = float(policy_return(init_params, jax.random.key(7), eval_key))
    after = float(policy_return(params, jax.random.key(7), eval_key))
    # Team return: -2 per step (two cats) plus 10 per cat on a catching cell. The untrained
    # (near-uniform) policy gets about -6 here, trained ones about +22 (seeds 0-2): require
    # at least one more catch per episode than before.
    assert after > before + 10.0, (before, after)
