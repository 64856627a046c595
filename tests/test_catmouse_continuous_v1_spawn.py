"""catmouse-continuous-v1's vectorised spawn (no MJX stepping: reset only, fast on CPU).

Crowded arenas (more bodies or obstacles than the default, near ``check()``'s crowding limit):
every entity is placed by the rounds (no fallback), nothing overlaps (bodies, walls, obstacles),
no mouse starts within catch range, and the layout is a pure function of the reset key.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.envs.catmouse_continuous import contact


def _layout(env, key):
    """What reset draws, plus whether the rounds placed every entity (``placed [E]``)."""
    c = env.cfg
    _, k_rho, k_pos, _ = jax.random.split(key, 4)
    rho = jax.random.uniform(k_rho, (env.n_obstacles,),
                             minval=c.obstacle_min_radius, maxval=c.obstacle_max_radius)
    pos, placed = contact._spawn(k_pos, env._clearance(rho), env._bounds(rho), c.arena_size,
                                 contact.SPAWN_CANDIDATES, contact.SPAWN_ROUNDS, env._clearance(rho, False),
                                 contact.SPAWN_RELAXED_ROUNDS, groups=(env.n_obstacles,))
    return pos, placed, env._clearance(rho, False)


@pytest.mark.parametrize("kw", [dict(n_cats=32, n_mice=16, n_obstacles=6),
                                dict(n_cats=64, n_mice=32, arena_size=6.0)], ids=["32+16+6obst", "64+32"])
def test_crowded_spawn_never_overlaps_and_follows_the_key(kw):
    env = swarm_bench.make("catmouse-continuous-v1", impl="jax", **kw)
    # 512 layouts (pure JAX, cheap); the MJX reset, the slow part on a CPU, on 8 of them.
    keys = jax.random.split(jax.random.key(11), 512)
    pos, placed, clear = jax.jit(jax.vmap(lambda k: _layout(env, k)))(keys)
    assert bool(placed.all())                                   # no fallback draw was needed
    d = np.linalg.norm(np.asarray(pos)[:, :, None] - np.asarray(pos)[:, None], axis=-1)
    e = d.shape[1]
    slack = (d - np.asarray(clear))[:, ~np.eye(e, dtype=bool)]
    assert slack.min() >= 0                                     # physical clearance + gap kept

    if env.n_obstacles == 0:
        return  # the MJX reset (slow to compile on a CPU) is checked on the arena with obstacles
    keys, pos = keys[:8], pos[:8]
    reset = jax.jit(jax.vmap(env.reset))  # compiled once, called three times
    state, ts = reset(keys)
    pen = jax.vmap(env.penetration)(state)
    for name in ("body", "wall", "obstacle"):
        assert float(pen[name].max()) == 0.0
    assert not bool(pen["inside"].any())
    k, n = env.n_obstacles, env.num_agents
    np.testing.assert_array_equal(np.asarray(state.qpos).reshape(8, -1, 2), np.asarray(pos)[:, k:])
    cm = np.linalg.norm(np.asarray(pos)[:, k:k + n, None] - np.asarray(pos)[:, None, k + n:], axis=-1)
    # 2 catch radii unless the relaxed rounds were needed (the 6-obstacle arena needs them at
    # times); even then no mouse starts within catch range.
    assert cm.min() > env.cfg.catch_radius
    again, _ = reset(keys)
    np.testing.assert_array_equal(np.asarray(again.qpos), np.asarray(state.qpos))
    np.testing.assert_array_equal(np.asarray(again.obstacles), np.asarray(state.obstacles))
    other, _ = reset(jax.random.split(jax.random.key(12), 8))
    assert not np.allclose(np.asarray(other.qpos), np.asarray(state.qpos))


def test_spawn_conflicts_go_to_the_lower_index_and_relaxed_rounds_fill_in():
    """Three entities that cannot all keep the full clearance in a 1 m box: the rounds place the
    first ones, the relaxed clearance lets the last one in, and nothing ends up closer than the
    clearance that placed it."""
    full = jnp.full((3, 3), 0.6) * (1 - jnp.eye(3))
    relaxed = jnp.full((3, 3), 0.2) * (1 - jnp.eye(3))
    bound = jnp.full((3,), 0.1)
    pos, placed = jax.jit(lambda k: contact._spawn(k, full, bound, 1.0, 8, 4, relaxed, 4))(jax.random.key(0))
    assert bool(placed.all())
    d = np.linalg.norm(np.asarray(pos)[:, None] - np.asarray(pos)[None], axis=-1)[~np.eye(3, dtype=bool)]
    assert d.min() >= 0.2 and (np.asarray(pos) >= 0.1).all() and (np.asarray(pos) <= 0.9).all()
