"""Continuous frames of a swarm stay readable: from ``draw.SWARM_FROM`` cats on, no ids,
observation discs or range rings, thin links, and every body a dot of at least
``draw.MIN_DOT_PX`` pixels (swarm_bench.rendering.arena), with a legend of only what is drawn."""

import jax
import numpy as np

import swarm_bench
from swarm_bench.core.locality import locality_info
from swarm_bench.rendering import render
from swarm_bench.rendering.arena import link_slots
from swarm_bench.rendering.draw import AGENT, SWARM_FROM, ArenaMap, swarm_style
from swarm_bench.rendering.frames import legend, painter

SIZE = 96


def test_a_swarm_frame_draws_dots_and_links_only():
    n = SWARM_FROM
    env = swarm_bench.make("catmouse-swarm", n_cats=n, n_mice=n // 2)
    state = jax.jit(env.reset)(jax.random.key(0))[0]
    frame = render(env, state, size=SIZE)[0]
    assert frame.shape == (SIZE, SIZE + SIZE // 2, 3) and swarm_style(n) and not swarm_style(n - 1)
    labels = [item.label for item in legend(env)]
    assert "agent" in labels and "comm link" in labels
    assert not {"agent (id)", "observation radius", "comm radius"} & set(labels)
    # Every cat is a visible blue dot (its 0.1 m body alone is a third of a pixel here).
    amap = ArenaMap(float(env.world_size), SIZE)
    pos = np.asarray(state.qpos).reshape(-1, 2)[:n]
    blue = [np.linalg.norm(frame[int(round(r)), int(round(c))].astype(float) - AGENT) < 60
            for c, r in amap.to_pixel(pos) if 0 <= c < SIZE and 0 <= r < SIZE]
    assert np.mean(blue) > 0.85
    # The scene holds the model's geoms plus exactly one capsule per communication link:
    # no discs, no labels; its budget grows as 32 slots per cat beyond 256, not as n^2.
    links = int(np.triu(np.asarray(locality_info(pos, env.comm_radius, env.metric)["comm"]), 1).sum())
    arena = painter(env, SIZE)._arena
    assert links > 0 and arena.scene.ngeom - arena.model.ngeom == links
    assert link_slots(1024) == 32 * 1024 and link_slots(20) == 190
