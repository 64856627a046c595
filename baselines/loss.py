"""The clipped PPO objective, shared by every algorithm of the family.

All algorithms differ only in what :class:`~swarm_bench.baselines.policy.ActorCritic`
feeds the networks; the loss sees per-stream log-probabilities, values, advantages
and returns of shape ``[B, K]`` and averages over both axes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from swarm_bench.baselines.config import AlgoConfig
from swarm_bench.baselines.policy import ActorCritic


@struct.dataclass
class Batch:
    """A minibatch of ``B`` samples (one sample = one env step of all agents)."""

    obs: jax.Array         # [B, A, obs_dim]
    gs: jax.Array          # [B, G]
    action: jax.Array      # [B, A] or [B, A, d]
    log_prob: jax.Array    # [B, K] behaviour log-probabilities
    value: jax.Array       # [B, K] values at collection time
    advantage: jax.Array   # [B, K]
    returns: jax.Array     # [B, K] value targets


def ppo_loss(policy: ActorCritic, cfg: AlgoConfig, params: dict,
             batch: Batch) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Clipped surrogate + (clipped) value loss - entropy bonus; returns ``(loss, stats)``."""
    logp, entropy = jax.vmap(policy.log_prob_entropy, in_axes=(None, 0, 0, 0))(
        params, batch.obs, batch.gs, batch.action)
    value = jax.vmap(policy.value, in_axes=(None, 0, 0))(params, batch.obs, batch.gs)

    adv = batch.advantage
    if cfg.norm_adv:
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    log_ratio = logp - batch.log_prob
    ratio = jnp.exp(log_ratio)
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - cfg.clip_eps, 1.0 + cfg.clip_eps) * adv)
    policy_loss = -surrogate.mean()

    v_err = jnp.square(value - batch.returns)
    if cfg.clip_value:
        v_clipped = batch.value + jnp.clip(value - batch.value, -cfg.clip_eps, cfg.clip_eps)
        v_err = jnp.maximum(v_err, jnp.square(v_clipped - batch.returns))
    value_loss = 0.5 * v_err.mean()
    ent = entropy.mean()
    ent_coef = cfg.ent_coef if policy.discrete else cfg.ent_coef_continuous
    loss = policy_loss + cfg.vf_coef * value_loss - ent_coef * ent
    stats = {
        "policy_loss": policy_loss,
        "value_loss": value_loss,
        "entropy": ent,
        # (r - 1) - log r >= 0: an unbiased, low-variance KL(old || new) estimator.
        "approx_kl": jnp.mean((ratio - 1.0) - log_ratio),
        "clip_frac": jnp.mean((jnp.abs(ratio - 1.0) > cfg.clip_eps).astype(jnp.float32)),
    }
    return loss, stats
