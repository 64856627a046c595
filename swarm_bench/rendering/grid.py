"""Top-down drawings of the grid tasks (Pillow): cells, agents, mice or trees, windows, links.

Shapes and colours (see the legend of every frame): agents are blue circles with their
id, mice red triangles (grey once caught), trees green squares with their strength in a
badge at the cell's corner (a grey stump once cut). Each agent's observation window is a
translucent square and communication links are lines, both in the colour of the agent's
communication component. Several entities on one cell are spread over the cell so each stays visible.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_bench.rendering.deps import need
from swarm_bench.rendering.draw import (
    AGENT,
    BACKGROUND,
    CAUGHT,
    GRIDLINE,
    MOUSE,
    TREE,
    component_colours,
    draw_shape,
    draw_trails,
    font,
)


def has_trees(env) -> bool:
    """True for Lumberjacks-like tasks (targets are trees with a strength)."""
    return getattr(getattr(env, "cfg", None), "n_trees", None) is not None


def cell_centre(pos: np.ndarray, px: float) -> np.ndarray:
    """``[..., 2]`` (row, col) cells -> ``[..., 2]`` (x, y) pixel centres for cells of ``px`` pixels."""
    pos = np.asarray(pos, np.float64)
    return np.stack([(pos[..., 1] + 0.5) * px, (pos[..., 0] + 0.5) * px], axis=-1)


def _slots(count: int) -> np.ndarray:
    """``[count, 2]`` offsets (fractions of a cell) spreading ``count`` markers over a cell."""
    if count <= 1:
        return np.zeros((max(count, 0), 2))
    k = math.ceil(math.sqrt(count))
    idx = np.arange(count)
    return np.stack([(idx % k + 0.5) / k - 0.5, (idx // k + 0.5) / k - 0.5], -1) * 0.9


def spread(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per entity: its offset within its cell (``[k, 2]`` cell fractions, x then y) and how
    many entities share the cell (``[k]``), so stacked entities are drawn side by side."""
    pos = np.asarray(pos).astype(np.int64)
    off = np.zeros((len(pos), 2))
    share = np.ones(len(pos), np.int64)
    if len(pos) == 0:
        return off, share
    _, inv, counts = np.unique(pos, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    for cell in np.flatnonzero(counts > 1):  # host-side drawing: a loop over shared cells
        members = np.flatnonzero(inv == cell)
        off[members] = _slots(len(members))
        share[members] = len(members)
    return off, share


def draw_board(env, size: int, agent_pos, target_pos, target_active, target_value, comm,
               components, trails=None) -> np.ndarray:
    """``[size, size, 3]`` uint8 drawing of one grid state (arguments as in ``LocalityView``
    plus ``comm`` ``[n, n]`` bool and ``components`` ``[n]`` int; ``trails``: ``(agent_paths
    [L, n, 2], mouse_paths [L, m', 2])`` recent cells, oldest first, drawn as fading lines
    through the cell centres; not for trees, which never move)."""
    image = need("PIL.Image", "drawing grid frames")
    draw = need("PIL.ImageDraw", "drawing grid frames")
    g = int(env.world_size)
    px = size / g
    im = image.new("RGB", (size, size), BACKGROUND)
    d = draw.Draw(im, "RGBA")
    for k in range(g + 1):
        x = min(round(k * px), size - 1)
        d.line((x, 0, x, size), fill=GRIDLINE, width=1)
        d.line((0, x, size, x), fill=GRIDLINE, width=1)
    agent_pos = np.asarray(agent_pos)
    colours = component_colours(components)
    centres = cell_centre(agent_pos, px)
    r = int(env.obs_radius)
    for (row, col), c in zip(agent_pos.astype(int), colours, strict=True):  # observation windows
        box = (max(col - r, 0) * px, max(row - r, 0) * px, min(col + r + 1, g) * px - 1,
               min(row + r + 1, g) * px - 1)
        d.rectangle(box, fill=tuple(c) + (40,), outline=tuple(c) + (170,), width=2)
    rc = int(env.comm_radius)
    if rc >= 0:  # communication windows: dashed outlines, inset so they never sit on a cell edge
        for (row, col), c in zip(agent_pos.astype(int), colours, strict=True):
            _dashed_box(d, ((col - rc) * px + 3, (row - rc) * px + 3, (col + rc + 1) * px - 4,
                            (row + rc + 1) * px - 4), tuple(c) + (255,), max(4.0, px / 6))
    if trails is not None:
        width = max(2, round(px / 14))
        draw_trails(d, cell_centre(trails[0], px), AGENT, width, px * 0.3)
        if not has_trees(env):
            draw_trails(d, cell_centre(trails[1], px), MOUSE, width, px * 0.34)
    _targets(d, env, px, np.asarray(target_pos), np.asarray(target_active, bool), np.asarray(target_value))
    n = len(agent_pos)
    comm = np.asarray(comm, bool)
    off, share = spread(agent_pos)
    pts = centres + off * px
    for i in range(n):
        for j in range(i + 1, n):
            if comm[i, j]:
                d.line((*pts[i], *pts[j]), fill=tuple(colours[i]) + (255,), width=max(2, round(px / 18)))
    f = font(max(9, round(px * 0.22 / np.sqrt(share.max()))))
    for i in range(n):
        rad = px * 0.3 / np.sqrt(share[i])
        draw_shape(d, "circle", *pts[i], rad, AGENT, outline=tuple(colours[i]), width=max(2, round(rad / 5)))
        d.text(tuple(pts[i]), str(i), fill=(255, 255, 255), font=f, anchor="mm")
    if has_trees(env):
        _strengths(d, px, np.asarray(target_pos), np.asarray(target_active, bool), np.asarray(target_value))
    return np.asarray(im)


def _dashed_box(d, box, colour, dash: float) -> None:
    """A dashed rectangle outline ``box = (x0, y0, x1, y1)`` (pixels), dashes of ``dash`` pixels."""
    x0, y0, x1, y1 = box
    sides = ((x0, x1, True, y0), (x0, x1, True, y1), (y0, y1, False, x0), (y0, y1, False, x1))
    for a, b, horizontal, at in sides:
        for s in np.arange(a, b, 2 * dash):
            e = min(s + dash, b)
            d.line((s, at, e, at) if horizontal else (at, s, at, e), fill=colour, width=1)


def _strengths(d, px, pos, active, value) -> None:
    """Each uncut tree's strength in a badge at its cell's lower-right corner, drawn last so
    the agents standing on the tree (the ones cutting it) never hide it."""
    f = font(max(9, round(px * 0.2)))
    side = px * 0.3
    for (row, col), v in zip(pos[active].astype(int), value[active], strict=True):
        x1, y1 = (col + 1) * px - 2, (row + 1) * px - 2
        d.rectangle((x1 - side, y1 - side, x1, y1), fill=TREE, outline=(255, 255, 255))
        d.text((x1 - side / 2, y1 - side / 2), str(int(v)), fill=(255, 255, 255), font=f, anchor="mm")


def _targets(d, env, px, pos, active, value) -> None:
    trees = has_trees(env)
    off, share = spread(pos)
    centres = cell_centre(pos, px) + off * px
    for k in range(len(pos)):
        rad = px * (0.42 if trees else 0.34) / np.sqrt(share[k])
        if trees:
            if active[k]:
                draw_shape(d, "square", *centres[k], rad, TREE)
            else:
                draw_shape(d, "square", *centres[k], rad * 0.45, CAUGHT)
        else:
            draw_shape(d, "triangle", *centres[k], rad * (1.0 if active[k] else 0.7),
                       MOUSE if active[k] else CAUGHT)
            if not active[k]:  # caught: a black cross over the grey body
                x, y, s = *centres[k], rad * 0.45
                for a, b in (((x - s, y - s), (x + s, y + s)), ((x - s, y + s), (x + s, y - s))):
                    d.line((*a, *b), fill=(0, 0, 0), width=max(2, round(px / 30)))
