"""Gaussian beliefs for the continuous arena (``metric == "euclidean"``).

Every agent ``i`` keeps, for every entity ``e`` (all agents, itself included, then all
targets), a 2-D Gaussian ``N(mean[i, e], cov[i, e])`` over the entity's position in
metres, *conditional on the entity still being in the game*, and ``caught[i, e]``, its
probability that the entity (a mouse) has been caught; for agents ``caught`` stays 0.
The belief about a mouse is the mixture ``caught * (out of the game) + (1 - caught) *
N(mean, cov)``.

One step of the filter (:func:`filter_step`), for agent ``i`` with component members
``C(i)`` (itself included):

1. Predict (:func:`predict`): means stay where they are (no motion model: the policies
   are unknown), clipped into the arena; the standard deviation grows by ``v_max / 2``
   per step (``v_max`` the entity's maximum speed in metres per step), so it tracks the
   disc of places the entity can have reached. ``caught`` grows by a hazard (default 0).
2. Pool the members' predictions counting shared information once
   (:func:`swarm_bench.belief.fusion.pool_weights`): members that merged at the previous
   step hold one belief and count once; distinct groups are fused by covariance
   intersection, the normalised product of their Gaussians with precisions scaled by
   weights summing to one (:func:`gaussian_product` with ``weights``). Pooling identical
   beliefs changes nothing.
3. Multiply in this step's evidence of every member. Observations are deterministic
   functions of the state, so the members' likelihoods are independent given the
   positions and their product is the exact joint likelihood:
   - absence: an entity not seen by any member lies outside the union of the members'
     observation discs (and inside the arena). The product of the Gaussian with that
     indicator is moment-matched back to a Gaussian (:func:`truncate_outside`, tensor
     equal-mass polar quadrature). The removed mass ``1 - Z`` updates ``caught`` by Bayes
     (a caught mouse is never seen active): ``caught' = caught / (caught + (1-caught) Z)``.
     When no mass is left (``Z`` ~ 0) a target is deduced caught; for an agent (which
     cannot vanish) the evidence contradicts the model and is ignored.
   - sighting: an entity seen by any member collapses to ``N(position, obs_std**2 I)``
     with ``caught = 0``; a target seen becoming inactive (caught this step) inside a
     member's disc sets ``caught = 1``. Sightings are exact, so several members seeing
     the same entity give the same collapse (no false sharpening).

All functions are pure, static-shaped and ``jit``/``vmap``-able.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_bench.belief.fusion import member_weights, pool_weights
from swarm_bench.core.components import component_sum
from swarm_bench.core.locality import same_component, within_radius

#: Mahalanobis radius squared of the 95% ellipse of a 2-D Gaussian (chi^2_2 quantile).
CHI2_95_2D = 5.991464547107979
#: Covariance inflation of the calibrated Gaussian belief (``BeliefEnv(calibrated=True)``):
#: the filter runs unchanged and agents (features, metrics) see ``N(mean, k * cov)``, with
#: ``k`` fitted so that the 95% ellipse holds 95% of the true positions on
#: catmouse-continuous-v0 (docs/beliefs.md, "Calibrated variant", gives the measurement).
CALIBRATED_COV_SCALE = 2.0


def inflate(b: GaussianBelief, scale: float) -> GaussianBelief:
    """``b`` with every covariance multiplied by ``scale`` (> 0); means and ``caught`` kept.

    The 95% ellipse of ``N(m, k S)`` is the ``chi^2_2`` quantile ``5.99 k`` ellipse of
    ``N(m, S)``: for truths drawn from ``N(m, S)`` its coverage is ``1 - exp(-5.99 k / 2)``.
    """
    return b.replace(cov=b.cov * jnp.float32(scale))
#: Polar quadrature of :func:`truncate_outside`: rings x angles nodes (144 points).
QUADRATURE_RINGS = 12
QUADRATURE_ANGLES = 12
_LOGIT_CLIP = 20.0


@struct.dataclass
class GaussianBelief:
    """Per-agent Gaussian beliefs.

    Attributes:
        mean: ``[n_agents, n_entities, 2]`` float32 metres.
        cov: ``[n_agents, n_entities, 2, 2]`` float32 square metres.
        caught: ``[n_agents, n_entities]`` float32 probability the entity is caught.
    """

    mean: jax.Array
    cov: jax.Array
    caught: jax.Array


def inv2(m: jax.Array) -> jax.Array:
    """Closed-form inverse of ``[..., 2, 2]`` matrices (exact, cheaper than LU)."""
    a, b, c, d = m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1]
    det = a * d - b * c
    out = jnp.stack([jnp.stack([d, -b], -1), jnp.stack([-c, a], -1)], -2)
    return out / det[..., None, None]


def symmetrize(m: jax.Array) -> jax.Array:
    """``(m + m^T) / 2`` over the last two axes (keeps covariances exactly symmetric)."""
    return 0.5 * (m + jnp.swapaxes(m, -1, -2))


def gaussian_product(means: jax.Array, covs: jax.Array, weights: jax.Array | None = None,
                     axis: int = 0) -> tuple[jax.Array, jax.Array]:
    """Normalised product of ``k`` 2-D Gaussians, itself Gaussian (exact).

    ``prod_j N(x; m_j, S_j)  ~  N(x; m, S)`` with precision ``S^-1 = sum_j S_j^-1`` and
    mean ``m = S sum_j S_j^-1 m_j`` (precision-weighted). With ``weights`` ``w_j >= 0``
    each factor is raised to the power ``w_j`` (precision ``w_j S_j^-1``); weights that sum
    to one give covariance intersection, which is idempotent (``k`` copies of one
    Gaussian return it) and never over-confident whatever the correlation of the inputs.

    Args:
        means: ``[k, 2]`` (or ``[..., k, ..., 2]`` with the factor axis ``axis``).
        covs: ``[k, 2, 2]`` (matching), symmetric positive definite.
        weights: optional ``[k]`` (matching ``means.shape[:-1]``) nonnegative exponents.
        axis: the factor axis of ``means`` (counted on ``means``; default 0).

    Returns:
        ``(mean [2], cov [2, 2])`` (the factor axis removed).
    """
    means = jnp.asarray(means, jnp.float32)
    covs = jnp.asarray(covs, jnp.float32)
    if means.shape[-1] != 2 or covs.shape[-2:] != (2, 2) or covs.shape[:-2] != means.shape[:-1]:
        raise ValueError(
            f"gaussian_product: means must be [k, 2] and covs [k, 2, 2] with the same k, got "
            f"{means.shape} and {covs.shape}"
        )
    axis = axis % (means.ndim - 1)
    prec = inv2(covs)
    if weights is not None:
        weights = jnp.asarray(weights, jnp.float32)
        if weights.shape != means.shape[:-1]:
            raise ValueError(f"gaussian_product: weights must have shape {means.shape[:-1]}, "
                             f"got {weights.shape}")
        prec = prec * weights[..., None, None]
    info = jnp.einsum("...ij,...j->...i", prec, means)
    prec_sum = jnp.sum(prec, axis=axis)
    cov = symmetrize(inv2(prec_sum))
    mean = jnp.einsum("...ij,...j->...i", cov, jnp.sum(info, axis=axis))
    return mean, cov


def prior(n_agents: int, n_entities: int, world_size: float) -> GaussianBelief:
    """Belief before any observation: the moment-matched uniform law of the arena.

    Mean at the centre, covariance ``world_size**2 / 12 * I`` (variance of a uniform
    variable on ``[0, world_size]``), caught probability 0.
    """
    w = float(world_size)
    mean = jnp.full((n_agents, n_entities, 2), 0.5 * w, jnp.float32)
    cov = jnp.broadcast_to(jnp.eye(2, dtype=jnp.float32) * (w * w / 12.0), (n_agents, n_entities, 2, 2))
    return GaussianBelief(mean, cov, jnp.zeros((n_agents, n_entities), jnp.float32))


def predict(b: GaussianBelief, max_step: jax.Array, world_size: float,
            hazard: jax.Array | float = 0.0) -> GaussianBelief:
    """One control step of prediction (reachable-set growth).

    Means stay (no motion model: the policies are unknown) and are clipped into the
    arena. The spread grows like the set of places the entity can reach: with ``s`` the
    standard deviation along the widest axis (``sqrt`` of the largest eigenvalue) and
    ``a = v_max / 2``, the covariance gains ``((s + a)^2 - s^2) I``, so after ``k`` steps
    from a sighting ``s ~ k v_max / 2``: the per-axis standard deviation of a uniform
    law on the reachable disc of radius ``k v_max``. An entity that ran straight away at
    full speed then sits at Mahalanobis radius 2, inside the 95% ellipse (2.45); a pure
    diffusion model (variance ``k v^2``) would be over-confident about such directed
    motion (fleeing mice, chasing cats).

    Args:
        b: current beliefs.
        max_step: ``[n_entities]`` maximum displacement per step (metres).
        world_size: arena side in metres.
        hazard: ``[n_entities]`` or scalar per-step probability of an unseen catch.
    """
    a = 0.5 * jnp.asarray(max_step, jnp.float32)[None, :]
    tr = b.cov[..., 0, 0] + b.cov[..., 1, 1]
    det = b.cov[..., 0, 0] * b.cov[..., 1, 1] - b.cov[..., 0, 1] * b.cov[..., 1, 0]
    lam = 0.5 * tr + jnp.sqrt(jnp.maximum(0.25 * tr * tr - det, 0.0))
    s = jnp.sqrt(jnp.maximum(lam, 0.0))
    grow = (2.0 * s * a + a * a)[..., None, None] * jnp.eye(2, dtype=jnp.float32)
    hazard = jnp.asarray(hazard, jnp.float32)
    caught = b.caught + (1.0 - b.caught) * hazard
    return GaussianBelief(jnp.clip(b.mean, 0.0, world_size), symmetrize(b.cov + grow), caught)


def _quadrature(rings: int = QUADRATURE_RINGS, angles: int = QUADRATURE_ANGLES
                ) -> tuple[np.ndarray, np.ndarray]:
    """Equal-mass polar rule for the standard 2-D normal: nodes ``[q, 2]``, weights ``[q]``.

    ``rings`` radii at the mid-quantiles of the chi-2 radius law, ``angles`` directions
    per ring (alternate rings rotated by half a step); every node carries mass ``1/q``.
    Radii are rescaled so that the rule reproduces the covariance ``I`` exactly, and its
    symmetry gives the mean 0 exactly. Stratifying the mass (unlike Gauss-Hermite, which
    is exact for polynomials but poor for the discontinuous disc indicators used here)
    keeps the error of a truncated mass below about ``1 / (2 * rings)``.
    """
    u = (np.arange(rings) + 0.5) / rings
    rad = np.sqrt(-2.0 * np.log1p(-u))
    rad = rad * np.sqrt(2.0 / np.mean(rad ** 2))
    pts = []
    for k in range(rings):
        th = 2.0 * np.pi * (np.arange(angles) + 0.5 * (k % 2)) / angles
        pts.append(np.stack([rad[k] * np.cos(th), rad[k] * np.sin(th)], -1))
    zz = np.concatenate(pts, 0)
    ww = np.full((zz.shape[0],), 1.0 / zz.shape[0])
    return zz.astype(np.float32), ww.astype(np.float32)


def chol2(cov: jax.Array) -> jax.Array:
    """Closed-form lower Cholesky factor of ``[..., 2, 2]`` SPD matrices."""
    a = jnp.maximum(cov[..., 0, 0], 1e-12)
    l11 = jnp.sqrt(a)
    l21 = cov[..., 1, 0] / l11
    l22 = jnp.sqrt(jnp.maximum(cov[..., 1, 1] - l21 * l21, 1e-12))
    zero = jnp.zeros_like(l11)
    return jnp.stack([jnp.stack([l11, zero], -1), jnp.stack([l21, l22], -1)], -2)


def truncate_outside(mean: jax.Array, cov: jax.Array, centres: jax.Array, use: jax.Array,
                     radius: float, world_size: float, min_var: float = 1e-6
                     ) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Moment-match ``N(mean, cov)`` times "outside every used disc, inside the arena".

    The indicator of ``{x : |x - c_k| > radius for every used k, x in [0, W]^2}`` times
    the Gaussian is not Gaussian; its mass ``Z``, mean and covariance are computed with a
    144-point equal-mass polar rule (:func:`_quadrature`) and returned as the
    moment-matched Gaussian (the ADF / assumed-density projection). Where ``Z`` is
    (numerically) zero the input is returned.

    Args:
        mean: ``[..., 2]``; cov: ``[..., 2, 2]``.
        centres: ``[k, 2]`` disc centres (observer positions, metres).
        use: ``[..., k]`` bool, which discs apply to each belief.
        radius: disc radius (observation radius, metres); negative = no disc.
        world_size: arena side (metres).
        min_var: variance floor added to the diagonal of the result.

    Returns:
        ``(mean, cov, z)`` with ``z`` ``[...]`` the probability of "outside every used
        disc" given "inside the arena" (the likelihood of not being seen); 0 where no
        quadrature point survives (then mean and cov are returned unchanged).
    """
    zq, wq = _quadrature()
    lower = chol2(cov)
    pts = mean[..., None, :] + jnp.einsum("...ij,qj->...qi", lower, zq)          # [..., q, 2]
    lead = pts.shape[:-1]
    inside = within_radius(pts.reshape(-1, 2), centres, radius, "euclidean")      # [*, k]
    inside = inside.reshape(*lead, centres.shape[0])
    hit = jnp.any(jnp.logical_and(inside, use[..., None, :]), axis=-1)            # [..., q]
    in_arena = jnp.all(jnp.logical_and(pts >= 0.0, pts <= world_size), axis=-1)
    keep = jnp.logical_and(~hit, in_arena).astype(jnp.float32) * wq               # [..., q]
    z = jnp.sum(keep, axis=-1)
    # Mass the arena alone keeps: leaving the arena is impossible, not evidence of a
    # catch, so callers use z / z_arena as the likelihood of "not seen".
    z_arena = jnp.sum(in_arena.astype(jnp.float32) * wq, axis=-1)
    safe = z > 1e-7
    zs = jnp.where(safe, z, 1.0)
    m = jnp.einsum("...q,...qi->...i", keep, pts) / zs[..., None]
    d = pts - m[..., None, :]
    c = jnp.einsum("...q,...qi,...qj->...ij", keep, d, d) / zs[..., None, None]
    c = symmetrize(c) + min_var * jnp.eye(2, dtype=jnp.float32)
    ratio = jnp.where(safe, z / jnp.maximum(z_arena, 1e-12), 0.0)
    return (jnp.where(safe[..., None], m, mean), jnp.where(safe[..., None, None], c, cov),
            jnp.clip(ratio, 0.0, 1.0))


def pool(b: GaussianBelief, components: jax.Array, prev_components: jax.Array) -> GaussianBelief:
    """Count-once pooling of predicted beliefs inside each communication component.

    Covariance intersection over the distinct previous groups (see module docstring and
    :mod:`swarm_bench.belief.fusion`); ``caught`` is pooled the same way in log-odds
    (weighted average of logits: idempotent, and certainty of one group wins).
    Returns the pooled belief of every agent (members of one component get the same).
    """
    score = 1.0 / jnp.maximum(jnp.trace(b.cov, axis1=-2, axis2=-1), 1e-12)   # [n, E]
    w = pool_weights(components, prev_components, score)                # [i, j, E]
    prec = inv2(b.cov)                                                   # [j, E, 2, 2]
    info = jnp.einsum("jeab,jeb->jea", prec, b.mean)
    prec_i = jnp.einsum("ije,jeab->ieab", w, prec)
    info_i = jnp.einsum("ije,jea->iea", w, info)
    cov = symmetrize(inv2(prec_i))
    mean = jnp.einsum("ieab,ieb->iea", cov, info_i)
    p = jnp.clip(b.caught, 0.0, 1.0)
    logit = jnp.clip(jnp.log(p) - jnp.log1p(-p), -_LOGIT_CLIP, _LOGIT_CLIP)
    caught = jax.nn.sigmoid(jnp.einsum("ije,je->ie", w, logit))
    caught = jnp.where(caught < 1e-8, 0.0, jnp.where(caught > 1 - 1e-8, 1.0, caught))
    return GaussianBelief(mean, cov, caught)


def pool_segments(b: GaussianBelief, components: jax.Array, prev_components: jax.Array) -> GaussianBelief:
    """:func:`pool` by segment reductions over the component labels (no ``[n, n, E]`` weights):
    ``O(n E log n)``. Equal to :func:`pool` up to float rounding (tested)."""
    score = 1.0 / jnp.maximum(jnp.trace(b.cov, axis1=-2, axis2=-1), 1e-12)   # [n, E]
    w = member_weights(components, prev_components, score)              # [j, E]
    prec = inv2(b.cov)                                                   # [j, E, 2, 2]
    info = jnp.einsum("jeab,jeb->jea", prec, b.mean)
    prec_i = component_sum(w[..., None, None] * prec, components)
    info_i = component_sum(w[..., None] * info, components)
    cov = symmetrize(inv2(prec_i))
    mean = jnp.einsum("ieab,ieb->iea", cov, info_i)
    p = jnp.clip(b.caught, 0.0, 1.0)
    logit = jnp.clip(jnp.log(p) - jnp.log1p(-p), -_LOGIT_CLIP, _LOGIT_CLIP)
    caught = jax.nn.sigmoid(component_sum(w * logit, components))
    caught = jnp.where(caught < 1e-8, 0.0, jnp.where(caught > 1 - 1e-8, 1.0, caught))
    return GaussianBelief(mean, cov, caught)


def filter_step(pred: GaussianBelief, *, components: jax.Array, prev_components: jax.Array,
                agent_pos: jax.Array, entity_pos: jax.Array, seen: jax.Array,
                witnessed_caught: jax.Array, is_target: jax.Array, obs_radius: float,
                world_size: float, obs_var: float) -> GaussianBelief:
    """Pool the members' predictions and apply every member's evidence of this step.

    Args:
        pred: predicted beliefs of all agents (:func:`predict`).
        components: ``[n]`` component labels now.
        prev_components: ``[n]`` component labels at the last step.
        agent_pos: ``[n, 2]`` observer positions (disc centres).
        entity_pos: ``[E, 2]`` true entity positions (used only where seen).
        seen: ``[n, E]`` bool, agent ``j`` observes entity ``e`` (active) this step.
        witnessed_caught: ``[n, E]`` bool, agent ``j`` sees entity ``e`` get caught.
        is_target: ``[E]`` bool, entity can be caught (mice) rather than an agent.
        obs_radius: metres.
        world_size: metres.
        obs_var: sighting variance (square metres).
    """
    pooled = pool(pred, components, prev_components)
    member = same_component(components).astype(jnp.float32)            # [i, j]
    seen_i = (member @ seen.astype(jnp.float32)) > 0.5                   # [i, E]
    caught_i = (member @ witnessed_caught.astype(jnp.float32)) > 0.5
    n, n_e = seen.shape
    use = jnp.broadcast_to(member[:, None, :] > 0.5, (n, n_e, n))
    mean, cov, z = truncate_outside(pooled.mean, pooled.cov, agent_pos, use, obs_radius, world_size)
    c = pooled.caught
    empty = z <= 1e-7
    denom = c + (1.0 - c) * z
    c_abs = jnp.where(empty, jnp.where(is_target[None, :], 1.0, c), c / jnp.maximum(denom, 1e-12))
    r = jnp.eye(2, dtype=jnp.float32) * obs_var
    mean = jnp.where(seen_i[..., None], entity_pos[None], mean)
    cov = jnp.where(seen_i[..., None, None], r, cov)
    caught = jnp.where(seen_i, 0.0, jnp.where(caught_i, 1.0, c_abs))
    caught = jnp.where(is_target[None, :], caught, 0.0)
    mean = jnp.where(caught_i[..., None], entity_pos[None], mean)
    cov = jnp.where(caught_i[..., None, None], r, cov)
    return GaussianBelief(jnp.clip(mean, 0.0, world_size), cov, caught)


def log_pdf(x: jax.Array, mean: jax.Array, cov: jax.Array) -> jax.Array:
    """Log density of ``N(mean, cov)`` at ``x`` (``[..., 2]``), in log(1/m^2)."""
    d = x - mean
    maha = jnp.einsum("...i,...ij,...j->...", d, inv2(cov), d)
    logdet = jnp.log(jnp.maximum(jnp.linalg.det(cov), 1e-30))
    return -0.5 * (maha + logdet) - jnp.log(2.0 * jnp.pi)


def metrics(b: GaussianBelief, entity_pos: jax.Array, tracked: jax.Array) -> dict[str, jax.Array]:
    """Belief-quality metrics per agent, averaged over its tracked entities.

    Args:
        b: beliefs ``[n, E]``.
        entity_pos: ``[E, 2]`` true positions.
        tracked: ``[n, E]`` bool, entity counts for agent ``i`` (other agents, active targets).

    Returns:
        ``belief_error`` (mean Euclidean distance of belief mean to truth, metres),
        ``belief_nll`` (mean ``-log((1 - caught) N(truth; mean, cov))``, nats),
        ``belief_calibration`` (fraction of truths inside the 95% ellipse), each ``[n]``.
    """
    x = jnp.broadcast_to(entity_pos[None], b.mean.shape)
    err = jnp.sqrt(jnp.sum((x - b.mean) ** 2, axis=-1))
    nll = -(log_pdf(x, b.mean, b.cov) + jnp.log(jnp.maximum(1.0 - b.caught, 1e-8)))
    d = x - b.mean
    inside = jnp.einsum("...i,...ij,...j->...", d, inv2(b.cov), d) <= CHI2_95_2D
    t = tracked.astype(jnp.float32)
    cnt = jnp.maximum(jnp.sum(t, axis=-1), 1.0)
    avg = lambda v: jnp.sum(v * t, axis=-1) / cnt
    return {"belief_error": avg(err), "belief_nll": avg(nll), "belief_calibration": avg(inside)}


def features(b: GaussianBelief, agent_pos: jax.Array, others: jax.Array, n_agents: int,
             world_size: float) -> jax.Array:
    """Compact per-agent policy features ``[n, (n-1) * 5 + n_targets * 6]`` float32.

    Per other agent (``others`` ``[n, n-1]`` int32 indices, in index order): relative
    mean ``(mean - own_pos) / W`` (2), ``log(var_x / W^2)``, ``log(var_y / W^2)``,
    correlation. Per target additionally its caught probability.
    """
    w = float(world_size)
    rel = (b.mean - agent_pos[:, None, :]) / w
    vx, vy = b.cov[..., 0, 0], b.cov[..., 1, 1]
    rho = b.cov[..., 0, 1] / jnp.sqrt(jnp.maximum(vx * vy, 1e-20))
    per = jnp.concatenate([rel, jnp.log(vx / (w * w))[..., None], jnp.log(vy / (w * w))[..., None],
                           rho[..., None]], -1)                                  # [n, E, 5]
    ag = jnp.take_along_axis(per[:, :n_agents], others[:, :, None], axis=1)      # [n, n-1, 5]
    tg = jnp.concatenate([per[:, n_agents:], b.caught[:, n_agents:, None]], -1)  # [n, M, 6]
    n = per.shape[0]
    return jnp.concatenate([ag.reshape(n, -1), tg.reshape(n, -1)], -1).astype(jnp.float32)


def feature_size(n_agents: int, n_targets: int) -> int:
    """Length of :func:`features` per agent."""
    return (n_agents - 1) * 5 + n_targets * 6
