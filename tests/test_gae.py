"""GAE against hand-computed values, including truncation bootstrapping and trace cuts."""

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_bench.baselines.gae import gae


def test_gae_hand_computed_with_truncation_and_termination():
    # gamma 0.9, lambda 0.5 -> gamma*lambda = 0.45.
    # t=3 terminated: delta = 4 - 2 = 2                              A3 = 2
    # t=2 normal:     delta = 3 + 0.9*2.0 - 1.5 = 3.3                A2 = 3.3 + 0.45*2 = 4.2
    # t=1 truncated:  delta = 2 + 0.9*10 (V(final_obs)) - 1.0 = 10   A1 = 10 (trace cut)
    # t=0 normal:     delta = 1 + 0.9*1.0 - 0.5 = 1.4                A0 = 1.4 + 0.45*10 = 5.9
    reward = jnp.array([1.0, 2.0, 3.0, 4.0])
    value = jnp.array([0.5, 1.0, 1.5, 2.0])
    terminated = jnp.array([False, False, False, True])
    truncated = jnp.array([False, True, False, False])
    # 99s must never be read: final values only matter at truncated steps.
    final_value = jnp.array([99.0, 10.0, 99.0, 99.0])
    adv, ret = gae(reward, value, jnp.float32(3.0), terminated, truncated, final_value, 0.9, 0.5)
    np.testing.assert_allclose(adv, [5.9, 10.0, 4.2, 2.0], rtol=1e-6)
    np.testing.assert_allclose(ret, [6.4, 11.0, 5.7, 4.0], rtol=1e-6)


def test_gae_bootstraps_last_value_when_the_rollout_ends_mid_episode():
    # delta1 = 0 + 0.5*1 - 0 = 0.5, A1 = 0.5; delta0 = 0, A0 = 0 + 0.5*1*0.5 = 0.25
    adv, _ = gae(jnp.zeros(2), jnp.zeros(2), jnp.float32(1.0), jnp.zeros(2, bool), jnp.zeros(2, bool),
                 jnp.zeros(2), 0.5, 1.0)
    np.testing.assert_allclose(adv, [0.25, 0.5], rtol=1e-6)


def test_terminated_wins_over_truncated():
    # A step flagged both ways is terminal: no bootstrap from the final value.
    adv, _ = gae(jnp.array([1.0]), jnp.array([0.0]), jnp.float32(5.0), jnp.array([True]),
                 jnp.array([True]), jnp.array([7.0]), 0.9, 0.95)
    np.testing.assert_allclose(adv, [1.0])


@pytest.mark.parametrize("lam", [0.0, 1.0])
def test_gae_closed_forms_with_batch_and_stream_axes(lam):
    rng = np.random.default_rng(0)
    T, E, K, gamma = 6, 3, 2, 0.9
    reward = rng.normal(size=(T, E, K)).astype(np.float32)
    value = rng.normal(size=(T, E, K)).astype(np.float32)
    last = rng.normal(size=(E, K)).astype(np.float32)
    no = jnp.zeros((T, E), bool)
    adv, _ = gae(jnp.asarray(reward), jnp.asarray(value), jnp.asarray(last), no, no,
                 jnp.zeros((T, E, K)), gamma, lam)
    nxt = np.concatenate([value[1:], last[None]], 0)
    if lam == 0.0:  # one-step TD error
        want = reward + gamma * nxt - value
    else:  # discounted reward-to-go + bootstrap - baseline
        want = np.zeros_like(reward)
        g = last.copy()
        for t in reversed(range(T)):
            g = reward[t] + gamma * g
            want[t] = g - value[t]
    np.testing.assert_allclose(adv, want, rtol=1e-5, atol=1e-5)


def test_flags_cut_each_env_separately():
    # Env 0 terminates at t=0, env 1 never: env 1's advantage at t=0 sees t=1, env 0's does not.
    reward = jnp.array([[1.0, 1.0], [1.0, 1.0]])
    value = jnp.zeros((2, 2))
    term = jnp.array([[True, False], [False, False]])
    adv, _ = gae(reward, value, jnp.zeros(2), term, jnp.zeros((2, 2), bool), jnp.zeros((2, 2)), 1.0, 1.0)
    np.testing.assert_allclose(adv, [[1.0, 2.0], [1.0, 1.0]])
