"""The actor-critic of one algorithm on one task: what each network reads and outputs.

:class:`ActorCritic` is the single place that decides, for ``ppo``, ``ippo``,
``ippo-belief`` and ``mappo``, which input the actor and the critic see and how many
value "streams" there are. Every method works on ONE environment (no env axis):
``obs [n_agents, obs_dim]``, ``gs [global_state_size]``; the trainer vmaps over
environments and minibatch samples.

- decentralised actor (ippo, ippo-belief, mappo): agent ``i`` acts on its own
  observation (plus a one-hot id when parameters are shared); one head each.
- centralised actor (ppo): one network reads the global state and has one head per
  agent; the joint log-probability is the sum over heads, and rewards are summed into
  one team stream, so there is ``K = 1`` value stream.
- centralised joint-action actor (ppo-joint, the paper's PPO): one network on the global
  state with ONE categorical head over all ``A^n`` joint actions (discrete tasks only);
  joint index ``j = sum_i a_i A^(n-1-i)`` (agent 0 most significant). Trajectories keep
  per-agent actions ``[n_agents]``, so everything downstream is shared with ``ppo``.
- decentralised critic (ippo): ``V_i(o_i)``; centralised critic (mappo): one network
  on the global state with one output per agent, ``K = n_agents`` streams.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np

from swarm_bench.baselines.config import (
    ALGORITHMS,
    JOINT_ACTION_ALGORITHMS,
    MAX_JOINT_ACTIONS,
    AlgoConfig,
    check_algo,
)
from swarm_bench.baselines.networks import (
    Actor,
    Critic,
    dist_entropy,
    dist_log_prob,
    dist_mode,
    dist_sample,
)


def check_joint_action_space(algo: str, action_space: gymnasium.Space, num_agents: int) -> None:
    """Refuse a joint-action actor where it cannot exist: one-line ``ValueError`` with the fix.

    It needs a discrete per-agent space of ``A`` actions and ``A^n <= MAX_JOINT_ACTIONS``.
    """
    if not hasattr(action_space, "n"):
        raise ValueError(f"{algo} needs a discrete action space (one categorical over joint "
                         "actions); this task is continuous: use --algo ppo (a Gaussian head per agent)")
    size = int(action_space.n) ** int(num_agents)
    if size > MAX_JOINT_ACTIONS:
        raise ValueError(f"{algo}: {action_space.n}^{num_agents} = {size} joint actions exceed "
                         f"the limit of {MAX_JOINT_ACTIONS}; use fewer agents or --algo ppo "
                         "(one head per agent)")


class ActorCritic:
    """Networks of ``algo`` for an env with the given sizes (static; not a pytree).

    Args:
        algo: one of :data:`swarm_bench.baselines.config.ALGORITHMS`.
        cfg: the algorithm config (network sizes, parameter sharing, agent ids).
        num_agents, obs_dim, global_state_size: env sizes.
        action_space: gymnasium ``Discrete`` or ``Box`` of ONE agent.
    """

    def __init__(self, algo: str, cfg: AlgoConfig, num_agents: int, obs_dim: int,
                 global_state_size: int, action_space: gymnasium.Space):
        check_algo(algo)
        self.algo = algo
        self.cfg = cfg
        self.actor_scope, self.critic_scope, _ = ALGORITHMS[algo]
        self.num_agents = int(num_agents)
        self.obs_dim = int(obs_dim)
        self.global_state_size = int(global_state_size)
        self.discrete = hasattr(action_space, "n")
        if self.discrete:
            self.act_dim = int(action_space.n)
        else:
            if len(action_space.shape) != 1:
                raise ValueError(f"continuous action spaces must be 1-D, got shape {action_space.shape}")
            self.act_dim = int(action_space.shape[0])
            self.low = jnp.asarray(action_space.low, jnp.float32)
            self.high = jnp.asarray(action_space.high, jnp.float32)
        # Independent parameter stacks only make sense for per-agent (local) networks.
        self.independent = not cfg.shared_params
        self.use_id = cfg.agent_id and cfg.shared_params
        centralised_actor = self.actor_scope == "global"
        self.joint = algo in JOINT_ACTION_ALGORITHMS
        if self.joint:
            check_joint_action_space(algo, action_space, self.num_agents)
        self.n_streams = 1 if centralised_actor else self.num_agents
        #: Entries of the actor's categorical output: ``A^n`` for a joint actor, else ``A``.
        self.head_size = self.act_dim ** self.num_agents if self.joint else self.act_dim
        heads = 1 if self.joint else (self.num_agents if centralised_actor else 1)
        self.actor = Actor(n_heads=heads, act_dim=self.head_size,
                           discrete=self.discrete, hidden=cfg.hidden, activation=cfg.activation,
                           init_log_std=cfg.init_log_std)
        critic_out = 1 if self.critic_scope == "local" else self.n_streams
        self.critic = Critic(n_out=critic_out, hidden=cfg.hidden, activation=cfg.activation)

    def _radix(self) -> jax.Array:
        """``[n_agents]`` int32 place values ``A^(n-1-i)`` of the joint action index."""
        return jnp.asarray(self.act_dim ** np.arange(self.num_agents - 1, -1, -1), jnp.int32)

    def encode_joint(self, actions: jax.Array) -> jax.Array:
        """Per-agent actions ``[n_agents]`` int -> joint index ``[1]`` int32 in ``[0, A^n)``."""
        return jnp.sum(actions.astype(jnp.int32) * self._radix(), keepdims=True)

    def decode_joint(self, joint: jax.Array) -> jax.Array:
        """Joint index ``[1]`` -> per-agent actions ``[n_agents]`` int32 (inverse of encode)."""
        return (joint[0] // self._radix()) % self.act_dim

    # ------------------------------------------------------------------ inputs
    def local_inputs(self, obs: jax.Array) -> jax.Array:
        """``[n_agents, obs_dim (+ n_agents)]``: observations with the optional one-hot id."""
        if not self.use_id:
            return obs
        return jnp.concatenate([obs, jnp.eye(self.num_agents, dtype=obs.dtype)], axis=-1)

    def _local_in_dim(self) -> int:
        return self.obs_dim + (self.num_agents if self.use_id else 0)

    def _apply_local(self, module, params, x: jax.Array):
        """Apply a per-agent module to ``x [n_agents, d]`` (shared or stacked params)."""
        in_axes = (0, 0) if self.independent else (None, 0)
        return jax.vmap(module.apply, in_axes=in_axes)(params, x)

    def _init_local(self, module, key: jax.Array):
        dummy = jnp.zeros((self._local_in_dim(),), jnp.float32)
        if self.independent:
            return jax.vmap(module.init, in_axes=(0, None))(jax.random.split(key, self.num_agents), dummy)
        return module.init(key, dummy)

    # ------------------------------------------------------------------ params
    def init(self, key: jax.Array) -> dict:
        """Fresh parameters ``{"actor": ..., "critic": ...}`` from ``key``."""
        k_actor, k_critic = jax.random.split(key)
        gs_dummy = jnp.zeros((self.global_state_size,), jnp.float32)
        if self.actor_scope == "local":
            actor = self._init_local(self.actor, k_actor)
        else:
            actor = self.actor.init(k_actor, gs_dummy)
        if self.critic_scope == "local":
            critic = self._init_local(self.critic, k_critic)
        else:
            critic = self.critic.init(k_critic, gs_dummy)
        return {"actor": actor, "critic": critic}

    # ------------------------------------------------------------------ heads
    def actor_out(self, params: dict, obs: jax.Array, gs: jax.Array):
        """Head outputs for all agents: logits ``[n_agents, n_actions]`` or ``(mean, log_std)``."""
        if self.actor_scope == "global":
            return self.actor.apply(params["actor"], gs)
        out = self._apply_local(self.actor, params["actor"], self.local_inputs(obs))
        return jax.tree.map(lambda a: a[:, 0], out)  # drop the single-head axis

    def value(self, params: dict, obs: jax.Array, gs: jax.Array) -> jax.Array:
        """Values ``[n_streams]`` (float32)."""
        if self.critic_scope == "global":
            return self.critic.apply(params["critic"], gs)
        return self._apply_local(self.critic, params["critic"], self.local_inputs(obs))[:, 0]

    def _streams(self, per_agent: jax.Array) -> jax.Array:
        """Per-agent ``[n_agents]`` -> per-stream ``[n_streams]`` (summed for centralised PPO)."""
        if self.n_streams == 1:
            return jnp.sum(per_agent, keepdims=True)
        return per_agent

    def stream_reward(self, reward: jax.Array) -> jax.Array:
        """Rewards ``[n_agents]`` -> ``[n_streams]`` (team sum for centralised PPO)."""
        return self._streams(reward)

    def to_env(self, raw_action: jax.Array) -> jax.Array:
        """Map sampled actions to valid env actions (continuous: clip to the Box)."""
        if self.discrete:
            return raw_action
        return jnp.clip(raw_action, self.low, self.high)

    def sample(self, params: dict, obs: jax.Array, gs: jax.Array,
               key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Stochastic actions: ``(raw_action [n_agents, ...], log_prob [n_streams])``.

        ``raw_action`` is unclipped (its log-probability is exact); pass it through
        :meth:`to_env` before stepping the environment.
        """
        out = self.actor_out(params, obs, gs)
        raw = dist_sample(self.discrete, out, key)
        if self.joint:  # one head: its log-probability is already the joint one ([1])
            return self.decode_joint(raw), dist_log_prob(True, out, raw)
        return raw, self._streams(dist_log_prob(self.discrete, out, raw))

    def log_prob_entropy(self, params: dict, obs: jax.Array, gs: jax.Array,
                         raw_action: jax.Array) -> tuple[jax.Array, jax.Array]:
        """``(log_prob [n_streams], entropy [n_streams])`` of ``raw_action`` (nats)."""
        out = self.actor_out(params, obs, gs)
        if self.joint:
            return dist_log_prob(True, out, self.encode_joint(raw_action)), dist_entropy(True, out)
        return (self._streams(dist_log_prob(self.discrete, out, raw_action)),
                self._streams(dist_entropy(self.discrete, out)))

    def act(self, params: dict, obs: jax.Array, gs: jax.Array, key: jax.Array) -> jax.Array:
        """Deterministic policy (mode of the distribution) for evaluation.

        Matches the ``act_fn(params, obs [n_agents, obs_dim], global_state, key)``
        interface of :func:`swarm_bench.evaluation.evaluate`; ``key`` is unused.
        """
        del key
        mode = dist_mode(self.discrete, self.actor_out(params, obs, gs))
        return self.decode_joint(mode) if self.joint else self.to_env(mode)


def make_actor_critic(env, algo: str, cfg: AlgoConfig) -> ActorCritic:
    """Build the :class:`ActorCritic` of ``algo`` for ``env`` (reads its spaces and sizes)."""
    obs_shape = tuple(env.observation_space.shape)
    if len(obs_shape) != 1:
        raise ValueError(f"{env.task_id}: observations must be flat vectors, got shape {obs_shape}")
    return ActorCritic(algo, cfg, env.num_agents, int(np.prod(obs_shape)), env.global_state_size,
                       env.action_space)
