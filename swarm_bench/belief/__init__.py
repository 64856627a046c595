"""Belief states for IPPO with Belief: Gaussian (continuous) and categorical (grid).

``make_belief_env(env)`` (also ``swarm_bench.make(task_id, belief=True)``) wraps a task;
:func:`gaussian_product` is the closed-form normalised product of 2-D Gaussians.
See ``docs/beliefs.md``.
"""

from swarm_bench.belief.categorical import CategoricalBelief, random_walk, transition_matrix
from swarm_bench.belief.fusion import pool_weights
from swarm_bench.belief.gaussian import GaussianBelief, gaussian_product
from swarm_bench.belief.wrapper import BeliefEnv, BeliefEnvState, make_belief_env

__all__ = [
    "gaussian_product", "GaussianBelief", "CategoricalBelief", "random_walk", "transition_matrix",
    "pool_weights", "make_belief_env", "BeliefEnv", "BeliefEnvState",
]
