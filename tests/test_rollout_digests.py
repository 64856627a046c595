"""Every task's random stream and physics are pinned by a SHA-256 digest of a rollout.

The leaderboard's entries are verified by re-running tasks from public keys, so the
outputs of a task version must never move: not with speed work, not with a new release
of jax, mujoco or mujoco-mjx. When a digest here changes, either the change is a bug, or
it is a new task version (``tasks/<id>-v<N+1>.toml``) with the old version kept; it is
never a new digest for the same version. docs/install.md says how upgrades of the
locked dependencies are checked against these digests.
"""

import hashlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.core.types import REWARD_TERM_PREFIX
from swarm_bench.core.wrappers import AutoReset, Batched


def rollout_digest(task: str, steps: int = 60, num_envs: int = 8, **overrides) -> str:
    """First 16 hex digits of the SHA-256 of every output of a short auto-reset rollout.

    Actions are uniform random from a fixed key: integers in ``[0, n)`` for discrete
    tasks, floats in ``[-1, 1]`` for continuous ones. Observations, rewards, flags and
    every info array of every step enter the digest in order.
    """
    env = Batched(AutoReset(swarm_bench.make(task, **overrides)), num_envs)
    state, _ = jax.jit(env.reset)(jax.random.key(3))
    step = jax.jit(env.step)
    key = jax.random.key(9)
    digest = hashlib.sha256()
    shape = (num_envs, *env.action_shape)
    for _ in range(steps):
        key, k_act = jax.random.split(key)
        if hasattr(env.action_space, "n"):
            actions = jax.random.randint(k_act, shape, 0, env.action_space.n)
        else:
            actions = jax.random.uniform(k_act, shape, minval=-1.0, maxval=1.0)
        state, ts = step(state, actions)
        # The per-term reward entries (info["reward/*"]) came after these digests were taken;
        # they are a view of the reward (test_reward_terms_add_up_to_the_reward), not new
        # dynamics, so the digest covers everything else exactly as before.
        info = {k: v for k, v in ts.info.items() if not k.startswith(REWARD_TERM_PREFIX)}
        for leaf in jax.tree.leaves((ts.obs, ts.reward, ts.terminated, ts.truncated, info)):
            digest.update(np.asarray(leaf).tobytes())
    return digest.hexdigest()[:16]


# Grid tasks (integer-valued; jax 0.10.x CPU, taken before the speed work of 2026-12-14 and
# unchanged by it).
PINNED = {
    ("catmouse-grid-v0", ()): "c55cddb3d7a08a06",
    ("lumberjacks-grid-v0", ()): "f1894f59c48051c4",
    ("catmouse-grid-v0", (("grid_size", 8), ("n_cats", 3), ("n_mice", 10), ("mouse_radius", 2))):
        "d0be81b9bc17e637",
}

# catmouse-continuous-v0 is floating-point physics, so its digest is recorded per jax minor
# that we have checked (x86-64 CPU, 2026-12-16): jax 0.10.2 on Python 3.11 and jax 0.11.2 on
# Python 3.12 with mujoco 4.0.1 + mujoco-mjx 3.17.0 from requirements/*.lock give the same
# digest, and so did mujoco-core 4.1.0 + mujoco-mjx 4.1.0 (jax 0.10.2): moving to 4.1 leaves
# v0's trajectories bit-identical on the CPU (docs/install.md).
CONTINUOUS_PINNED = {
    (): {"0.10": "531b4fa0e8e3e46f", "0.11": "531b4fa0e8e3e46f"},
    # With distance shaping on (the default is off): taken before and after the reward was
    # split into reported terms (2026-12-16), identical on jax 0.10.2 and 0.11.2.
    (("shaping_coef", 0.05),): {"0.10": "b7f1dfa1cc684ac7", "0.11": "b7f1dfa1cc684ac7"},
}


@pytest.mark.parametrize("task,overrides", list(PINNED), ids=["catmouse", "lumberjacks", "catmouse-8x8"])
def test_grid_random_streams_are_pinned(task, overrides):
    assert rollout_digest(task, **dict(overrides)) == PINNED[(task, overrides)]


@pytest.mark.parametrize("overrides", list(CONTINUOUS_PINNED), ids=["default", "shaped"])
def test_catmouse_continuous_v0_physics_is_pinned(overrides):
    minor = ".".join(jax.__version__.split(".")[:2])
    pinned = CONTINUOUS_PINNED[overrides]
    assert minor in pinned, (
        f"no catmouse-continuous-v0 digest recorded for jax {jax.__version__}: run this test on "
        "the locked versions (requirements/*.lock) or record a digest after checking that v0's "
        "trajectories did not move")
    assert rollout_digest("catmouse-continuous-v0", steps=40, num_envs=4, **dict(overrides)) == pinned[minor]


@pytest.mark.parametrize("task,overrides", [
    ("catmouse-grid-v0", {}), ("lumberjacks-grid-v0", {}), ("catmouse-grid-v0", {"rules": "paper-code"}),
    ("lumberjacks-grid-v0", {"rules": "paper-code", "max_steps": 50}),
    ("catmouse-continuous-v0", {"shaping_coef": 0.05}),
], ids=["catmouse", "lumberjacks", "catmouse-paper", "lumberjacks-paper", "continuous-shaped"])
def test_reward_terms_add_up_to_the_reward(task, overrides):
    """info["reward/<term>"] ([n_agents] each) sum, in order, to the reward, on every step."""
    env = Batched(AutoReset(swarm_bench.make(task, **overrides)), 8)
    state, ts = jax.jit(env.reset)(jax.random.key(0))
    step = jax.jit(env.step)
    # Half the envs act at random, half chase greedily (so that catches and cuts happen).
    greedy = jax.jit(lambda s, k: jax.vmap(env.env.greedy_actions)(s, jax.random.split(k, 8)))
    key, seen = jax.random.key(1), {}
    for _ in range(40):
        key, k, kg = jax.random.split(key, 3)
        shape = (8, *env.action_shape)
        if hasattr(env.action_space, "n"):
            actions = jax.random.randint(k, shape, 0, env.action_space.n)
        else:
            actions = jax.random.uniform(k, shape, minval=-1.0, maxval=1.0)
        actions = jnp.where(jnp.arange(8).reshape((8,) + (1,) * (actions.ndim - 1)) < 4,
                            actions, greedy(state, kg).astype(actions.dtype))
        state, ts = step(state, actions)
        terms = {k: np.asarray(v) for k, v in ts.info.items() if k.startswith(REWARD_TERM_PREFIX)}
        assert all(v.shape == ts.reward.shape for v in terms.values())
        # Exact for the integer-valued grid rewards; the shaping term may be fused (FMA) by XLA.
        np.testing.assert_allclose(sum(terms.values()), np.asarray(ts.reward), rtol=1e-6, atol=1e-6)
        for k, v in terms.items():
            seen[k] = seen.get(k, False) or bool(np.any(v != 0))
    # Every term actually happened at least once (catches/cuts, the step cost, shaping).
    assert seen and all(seen.values()), seen
