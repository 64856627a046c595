"""Belief panels keep every believed ellipse inside the arena they describe (issue 34: in
the GIF the ellipses spilled out of their panel), and say what they draw in a legend."""

from __future__ import annotations

import numpy as np

import swarm_bench
from swarm_bench.rendering.belief import gaussian_panel
from swarm_bench.rendering.draw import BACKGROUND, ArenaMap


def test_wide_ellipses_are_clipped_to_the_arena_and_a_legend_is_drawn():
    env = swarm_bench.make("catmouse-continuous")
    n, e = env.num_agents, env.num_agents + env.n_mice
    size = 320
    mean = np.full((e, 2), 0.05)  # every entity believed in the corner, with a 4 m wide spread
    cov = np.tile(np.eye(2) * 4.0, (e, 1, 1))
    img = gaussian_panel(env, size, 0, mean, cov, np.zeros(e), np.full((n, 2), 0.05))
    amap = ArenaMap(float(env.world_size), size)
    left = int(amap.to_pixel([0.0, 0.0])[0])
    top = int(amap.to_pixel([0.0, env.world_size])[1])
    # The pad left of the arena's wall, between the title and the legend, is untouched.
    margin = img[top + 20:size - 20, : max(left - 2, 1)]
    assert margin.size and np.all(margin == np.asarray(BACKGROUND, np.uint8))
    # Inside the arena the corner ellipse is drawn (not background).
    inside = img[size // 2, left + 10]
    assert not np.array_equal(inside, np.asarray(BACKGROUND, np.uint8))
    # The legend row under the arena holds both entity colours.
    legend = img[-14:].reshape(-1, 3).astype(int)
    from swarm_bench.rendering.draw import AGENT, MOUSE

    for colour in (AGENT, MOUSE):
        assert np.min(np.abs(legend - np.asarray(colour)).sum(1)) < 10, colour
