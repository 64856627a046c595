"""baselines.rollout.rollout_deferred: the critic run once after the scan gives today's rollout."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from swarm_bench.baselines import rollout as R
from swarm_bench.baselines import train as T
from swarm_bench.baselines.run import new_run


@pytest.mark.parametrize("task,algo", [("catmouse-grid", "mappo")])  # global critic: [T, E, G] states
def test_deferred_values_equal_the_per_step_values(task, algo):
    tiny = {"num_envs": 4, "num_steps": 6, "num_minibatches": 1, "hidden_layers": 1, "hidden_size": 16}
    _, _, setup = new_run(task, {}, algo, tiny, [0], 1000, eval_episodes=0)
    s = T.init(setup, jax.random.key(3))
    run = lambda f: jax.jit(lambda s: f(setup.env, setup.policy, s.params, s.env, 6))(s)  # noqa: E731
    (ca, a), (cb, b) = run(R.rollout), run(R.rollout_deferred)
    assert float(np.abs(a.value).max()) > 0 and a.value.shape == (6, 4, b.value.shape[-1])
    for x, y in zip(jax.tree.leaves((ca.obs, a)), jax.tree.leaves((cb.obs, b)), strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-6, atol=1e-6)
