"""Actor and critic networks and the action distributions of the PPO family.

Two Flax modules:

- :class:`Actor` maps one input vector to ``n_heads`` action distributions: logits
  ``[n_heads, n_actions]`` for a categorical head, or a mean ``[n_heads, act_dim]``
  plus a state-independent ``log_std`` parameter of the same shape for a diagonal
  Gaussian head. Decentralised actors use ``n_heads=1`` per agent; the centralised
  PPO actor reads the global state and has one head per agent.
- :class:`Critic` maps one input vector to ``n_out`` values.

The distribution helpers below work on the raw head outputs (a logits array, or a
``(mean, log_std)`` tuple) so no distribution objects travel through ``jit``.
Continuous actions are sampled unclipped (the log-probability belongs to the sampled
value) and clipped to the action space only where they enter the environment.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

_ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu}
_LOG_2PI_E = float(np.log(2.0 * np.pi * np.e))
_LOG_2PI = float(np.log(2.0 * np.pi))


def _torso(x: jax.Array, hidden: Sequence[int], activation: str) -> jax.Array:
    """Dense layers with orthogonal(sqrt 2) init, the PPO default."""
    act = _ACTIVATIONS[activation]
    for width in hidden:
        x = act(nn.Dense(width, kernel_init=nn.initializers.orthogonal(np.sqrt(2.0)),
                         bias_init=nn.initializers.zeros)(x))
    return x


class Actor(nn.Module):
    """Policy network: ``x [in_dim] -> head outputs for n_heads agents``.

    Attributes:
        n_heads: number of per-agent heads (1 for a decentralised actor).
        act_dim: number of discrete actions, or the continuous action dimension.
        discrete: categorical (True) or diagonal Gaussian (False) head.
        hidden: widths of the hidden layers.
        activation: ``"tanh"`` or ``"relu"``.
        init_log_std: initial value of the Gaussian ``log_std`` parameter.
    """

    n_heads: int
    act_dim: int
    discrete: bool
    hidden: tuple[int, ...]
    activation: str = "tanh"
    init_log_std: float = 0.0

    @nn.compact
    def __call__(self, x: jax.Array):
        """Logits ``[n_heads, act_dim]``, or ``(mean, log_std)`` both ``[n_heads, act_dim]``."""
        h = _torso(x, self.hidden, self.activation)
        # Small output init keeps the initial policy close to uniform / zero-mean.
        out = nn.Dense(self.n_heads * self.act_dim, kernel_init=nn.initializers.orthogonal(0.01),
                       bias_init=nn.initializers.zeros)(h)
        out = out.reshape(self.n_heads, self.act_dim)
        if self.discrete:
            return out
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std),
                             (self.n_heads, self.act_dim))
        return out, log_std


class Critic(nn.Module):
    """Value network: ``x [in_dim] -> values [n_out]``."""

    n_out: int
    hidden: tuple[int, ...]
    activation: str = "tanh"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        """Values ``[n_out]`` (float32)."""
        h = _torso(x, self.hidden, self.activation)
        return nn.Dense(self.n_out, kernel_init=nn.initializers.orthogonal(1.0),
                        bias_init=nn.initializers.zeros)(h)


# ----------------------------------------------------------------- distributions
def dist_sample(discrete: bool, out, key: jax.Array) -> jax.Array:
    """Sample one action per head: int32 ``[n_heads]`` or float32 ``[n_heads, act_dim]``."""
    if discrete:
        return jax.random.categorical(key, out, axis=-1).astype(jnp.int32)
    mean, log_std = out
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)


def dist_mode(discrete: bool, out) -> jax.Array:
    """Most likely action per head (argmax, or the Gaussian mean)."""
    if discrete:
        return jnp.argmax(out, axis=-1).astype(jnp.int32)
    return out[0]


def dist_log_prob(discrete: bool, out, action: jax.Array) -> jax.Array:
    """Log-probability of ``action`` under each head, ``[n_heads]`` (nats)."""
    if discrete:
        logp = jax.nn.log_softmax(out, axis=-1)
        return jnp.take_along_axis(logp, action[..., None].astype(jnp.int32), axis=-1)[..., 0]
    mean, log_std = out
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * _LOG_2PI, axis=-1)


def dist_entropy(discrete: bool, out) -> jax.Array:
    """Entropy of each head, ``[n_heads]`` (nats)."""
    if discrete:
        logp = jax.nn.log_softmax(out, axis=-1)
        return -jnp.sum(jnp.exp(logp) * logp, axis=-1)
    _, log_std = out
    return jnp.sum(log_std + 0.5 * _LOG_2PI_E, axis=-1)
