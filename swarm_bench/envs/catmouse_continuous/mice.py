"""Scripted evasive mice of catmouse-continuous, in pure JAX (no loops, vmap-able).

Each uncaught mouse senses the cats within its own radius ``sense_radius`` (Euclidean):

- **Flee** when it senses at least one cat: run at ``flee_speed`` directly away from the
  seen cats, each weighted by inverse distance (the flee vector is
  ``sum_c (m - c) / |m - c|^2``: the unit direction away from cat c times 1/distance), with a
  small Gaussian angular noise ``flee_noise`` (radians).
- **Wander** otherwise: keep a heading that changes smoothly (Gaussian increments of std
  ``wander_noise`` radians per control step) and move at ``wander_speed``.
- **Walls**: a mouse touching a wall never pushes into it. Fleeing, the blocked wall-normal
  component is removed and the rest renormalised to full speed, so the mouse slides along
  the wall. In a corner (both components blocked) it escapes along the wall whose flee
  component is smaller, away from that wall (it passes the cat on the side where the cat is
  farther off). Wandering, the heading is reflected off the wall like a billiard ball.

Caught mice get zero velocity. Mice are moved kinematically: the env writes these
velocities into their slide joints' ``qvel`` before the physics step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarm_bench.core.locality import observation_mask

#: Positions within this distance (m) of a wall bound count as touching it.
WALL_EPS = 1e-4


def mouse_velocities(
    key: jax.Array,
    mouse_pos: jax.Array,
    heading: jax.Array,
    active: jax.Array,
    cat_pos: jax.Array,
    lo: float,
    hi: float,
    *,
    sense_radius: float,
    flee_speed: float,
    wander_speed: float,
    flee_noise: float,
    wander_noise: float,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Velocities of the mice for the next control step.

    Args:
        key: PRNG key (consumed).
        mouse_pos: ``[M, 2]`` mouse centres, metres.
        heading: ``[M]`` current wander heading, radians.
        active: ``[M]`` bool, mouse not caught.
        cat_pos: ``[N, 2]`` cat centres, metres.
        lo, hi: the band a mouse centre may occupy on each axis, metres (radius, L - radius).
        sense_radius: m; flee_speed, wander_speed: m/s; flee_noise, wander_noise: radians.

    Returns:
        ``(velocity [M, 2] m/s, new_heading [M] radians, fleeing [M] bool)``.
    """
    k_flee, k_wander = jax.random.split(key)
    m = mouse_pos.shape[0]
    seen = observation_mask(mouse_pos, cat_pos, sense_radius, "euclidean")       # [M, N]
    diff = mouse_pos[:, None, :] - cat_pos[None, :, :]                           # [M, N, 2]
    d2 = jnp.maximum(jnp.sum(diff * diff, axis=-1), 1e-12)
    flee = jnp.sum(jnp.where(seen, 1.0 / d2, 0.0)[..., None] * diff, axis=1)     # [M, 2]
    fleeing = jnp.any(seen, axis=1) & active

    flee_ang = jnp.arctan2(flee[:, 1], flee[:, 0]) + flee_noise * jax.random.normal(k_flee, (m,))
    wander_ang = heading + wander_noise * jax.random.normal(k_wander, (m,))
    ang = jnp.where(fleeing, flee_ang, wander_ang)
    u = jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)                         # [M, 2]

    # A component is blocked when the mouse touches a wall and would move into it.
    blocked = ((mouse_pos <= lo + WALL_EPS) & (u < 0)) | ((mouse_pos >= hi - WALL_EPS) & (u > 0))

    # Fleeing: slide along the wall (drop the blocked component, renormalise).
    slide = jnp.where(blocked, 0.0, u)
    norm = jnp.linalg.norm(slide, axis=-1, keepdims=True)
    corner = jnp.all(blocked, axis=-1, keepdims=True) | (norm < 1e-6)
    # Corner escape: move inward along the axis with the smaller |flee| component.
    esc_axis = jnp.argmin(jnp.abs(u), axis=-1)                                   # [M]
    inward = jnp.where(u < 0, 1.0, -1.0)        # away from the wall the mouse runs into
    escape = jax.nn.one_hot(esc_axis, 2, dtype=u.dtype) * inward
    flee_dir = jnp.where(corner, escape, slide / jnp.maximum(norm, 1e-6))

    # Wandering: reflect the blocked components.
    wander_dir = jnp.where(blocked, -u, u)

    direction = jnp.where(fleeing[:, None], flee_dir, wander_dir)
    speed = jnp.where(fleeing, flee_speed, wander_speed) * active
    new_heading = jnp.arctan2(direction[:, 1], direction[:, 0])
    return direction * speed[:, None], new_heading, fleeing
