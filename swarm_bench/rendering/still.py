"""Stills in the paper style: a few states of a trajectory as one figure, PNG, SVG or PDF.

``swarm-bench render ... --out still.svg`` (or ``.pdf``, ``.png``) and :func:`write_still`
draw :data:`STILL_FRAMES` evenly spaced states of a trajectory as panels of one
matplotlib figure (2-D, top down, vector shapes: what a paper prints), with one legend
for the whole figure:

- plain light floor; the arena's walls (continuous) as a solid black edge; grid cells as
  thin lines;
- agents blue discs with their id; mice red (grid: triangles); caught mice grey with a
  black cross; trees green squares with their strength (cut: a small grey stump);
  obstacles (catmouse-continuous-v1) grey discs of their footprint radius;
- each agent's **observation** range as a filled translucent disc (grid: window) and
  its **communication** range as a dashed outline (they can differ), both in the colour
  of the agent's communication component; links between agents in range as thick lines
  in that colour;
- each agent's and each running mouse's **trail** over the last
  :data:`~swarm_bench.rendering.draw.TRAIL_STEPS` steps as a thin faded line;
- ids only up to :data:`~swarm_bench.rendering.draw.LABELS_UP_TO` agents, and from
  :data:`~swarm_bench.rendering.draw.SWARM_FROM` on the swarm style of the frames: no
  ranges, rings, ids or trails, thin links, and every body a dot of a fixed printed size
  (a 0.1 m cat is a fraction of a point in a 64 m arena), never clipped at the walls.

Every shape carries a ``gid`` (``agent:3``, ``mouse:1``, ``link:0-2``, ``trail:0``, ``id:3``,
``panel:4``...; the swarm style's collections ``agents``, ``mice``, ``caught``, ``links``),
so an SVG can be read back and its contents counted. Sizes are the task's own (metres or
cells), not pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.rendering.draw import (
    AGENT,
    CAUGHT,
    LABELS_UP_TO,
    MOUSE,
    TRAIL_STEPS,
    TREE,
    component_colours,
    swarm_style,
    trail_shade,
)
from swarm_bench.rendering.frames import HostTrajectory, episode_starts, trails

#: States drawn in a still (evenly spaced over the trajectory) and panels per row.
STILL_FRAMES = 6
STILL_COLUMNS = 3
#: Printed diameter (points) of a body in the swarm style.
SWARM_DOT_PT = 2.6
#: Formats a still is written as.
STILL_FORMATS = (".png", ".svg", ".pdf")
_FLOOR = "#fbfbf9"
_CELL_LINE = "#d9d9d6"


def _hex(rgb) -> str:
    r, g, b = (int(v) for v in rgb)
    return f"#{r:02x}{g:02x}{b:02x}"


def _trails(ax, h: HostTrajectory, k: int, to_xy) -> None:
    """Each agent's and running mouse's path over the last steps up to frame ``k``
    (``to_xy``: positions -> plot coordinates), faded, under the bodies."""
    agents, mice = trails(h, episode_starts(h.t), k)
    for paths, colour, name in ((agents, AGENT, "trail"), (mice, MOUSE, "mouse-trail")):
        if len(paths) < 2:
            continue
        xy = to_xy(paths)
        for i in range(xy.shape[1]):  # host-side drawing, one line per body
            path = xy[:, i]
            if np.ptp(path, axis=0).max() > 0:
                ax.plot(path[:, 0], path[:, 1], color=_hex(trail_shade(colour, 0.3)), lw=1.1,
                        solid_capstyle="round", zorder=1.6, gid=f"{name}:{i}")


def still_indices(n_frames: int, n: int = STILL_FRAMES) -> np.ndarray:
    """Up to ``n`` frame indices evenly spaced over ``n_frames`` (first and last included)."""
    if n_frames < 1:
        raise ValueError("a still needs at least one state")
    return np.unique(np.linspace(0, n_frames - 1, min(n, n_frames)).round().astype(int))


def _grid_panel(ax, env, h: HostTrajectory, k: int) -> None:
    from matplotlib.patches import Circle, Polygon, Rectangle

    from swarm_bench.rendering.grid import has_trees, spread

    g = int(env.world_size)
    ax.add_patch(Rectangle((0, 0), g, g, fc=_FLOOR, ec="black", lw=1.6, zorder=0, gid="floor"))
    for x in range(1, g):
        ax.plot([x, x], [0, g], color=_CELL_LINE, lw=0.6, zorder=0.5)
        ax.plot([0, g], [x, x], color=_CELL_LINE, lw=0.6, zorder=0.5)
    pos = np.asarray(h.agent_pos[k]).astype(int)
    colours = [_hex(c) for c in component_colours(h.components[k])]
    r_obs, r_comm = int(env.obs_radius), int(env.comm_radius)
    for i, ((row, col), c) in enumerate(zip(pos, colours, strict=True)):
        x0, y0 = max(col - r_obs, 0), max(row - r_obs, 0)
        ax.add_patch(Rectangle((x0, y0), min(col + r_obs + 1, g) - x0, min(row + r_obs + 1, g) - y0, fc=c,
                               alpha=0.16, lw=0, zorder=1, gid=f"obs:{i}"))
        if r_comm >= 0:
            ax.add_patch(Rectangle((col - r_comm + 0.04, row - r_comm + 0.04), 2 * r_comm + 0.92,
                                   2 * r_comm + 0.92, fill=False, ec=c, lw=1.0, ls=(0, (3, 2)), zorder=1.2,
                                   gid=f"comm:{i}"))
    off, share = spread(pos)
    centres = np.stack([pos[:, 1] + 0.5, pos[:, 0] + 0.5], -1) + off
    comm = np.asarray(h.comm[k], bool)
    for i, j in zip(*np.nonzero(np.triu(comm, 1)), strict=True):
        ax.plot(*zip(centres[i], centres[j], strict=True), color=colours[i], lw=2.4, solid_capstyle="round",
                zorder=2, gid=f"link:{i}-{j}")
    tpos = np.asarray(h.target_pos[k]).astype(int)
    active = np.asarray(h.target_active[k], bool)
    toff, tshare = spread(tpos)
    tc = np.stack([tpos[:, 1] + 0.5, tpos[:, 0] + 0.5], -1) + toff
    trees = has_trees(env)
    for m, ((x, y), on) in enumerate(zip(tc, active, strict=True)):
        s = 0.36 / np.sqrt(tshare[m])
        if trees:
            side = 2 * s if on else 0.7 * s
            ax.add_patch(Rectangle((x - side / 2, y - side / 2), side, side, fc=_hex(TREE if on else CAUGHT),
                                   ec="white", lw=0.5, zorder=3, gid=f"tree:{m}"))
            if on:
                ax.text(x, y, str(int(h.target_value[k][m])), color="white", ha="center", va="center",
                        fontsize=6, zorder=3.5)
        else:
            tri = [(x, y - s), (x + s, y + 0.8 * s), (x - s, y + 0.8 * s)]
            ax.add_patch(Polygon(tri, closed=True, fc=_hex(MOUSE if on else CAUGHT), ec="white", lw=0.5,
                                 zorder=3, gid=f"mouse:{m}" if on else f"caught:{m}"))
            if not on:
                ax.plot([x], [y + 0.2 * s], marker="x", color="black", ms=4, mew=1.2, zorder=3.5)
    _trails(ax, h, k, lambda p: np.stack([p[..., 1] + 0.5, p[..., 0] + 0.5], -1))
    for i, (x, y) in enumerate(centres):
        r = 0.3 / np.sqrt(share[i])
        ax.add_patch(Circle((x, y), r, fc=_hex(AGENT), ec=colours[i], lw=1.4, zorder=4, gid=f"agent:{i}"))
        ax.text(x, y, str(i), color="white", ha="center", va="center", fontsize=6, zorder=4.5, gid=f"id:{i}")
    ax.set_xlim(-0.05, g + 0.05)
    ax.set_ylim(g + 0.05, -0.05)  # row 0 at the top, as in the frames


def _continuous_panel(ax, env, h: HostTrajectory, k: int) -> None:
    from matplotlib.patches import Circle, Rectangle

    L = float(env.world_size)
    floor = Rectangle((0, 0), L, L, fc=_FLOOR, ec="black", lw=2.4, zorder=0, gid="floor")
    ax.add_patch(floor)
    if h.obstacles is not None:
        for m, (x, y, r) in enumerate(np.asarray(h.obstacles[k], np.float64)):
            ax.add_patch(Circle((x, y), r, fc="0.62", ec="0.35", lw=0.6, zorder=0.8, gid=f"obstacle:{m}"))
    pos = np.asarray(h.agent_pos[k], np.float64)
    colours = [_hex(c) for c in component_colours(h.components[k])]
    if swarm_style(len(pos)):
        _swarm_panel(ax, env, h, k, pos, colours)
    else:
        _ranges_links_bodies(ax, env, h, k, pos, colours, floor)
    pad = 0.06 * L
    ax.set_xlim(-pad, L + pad)
    ax.set_ylim(-pad, L + pad)


def _swarm_panel(ax, env, h: HostTrajectory, k: int, pos: np.ndarray, colours: list[str]) -> None:
    """The swarm style: links as one thin collection, every body a dot of
    :data:`SWARM_DOT_PT` points drawn above the walls and never clipped."""
    from matplotlib.collections import LineCollection

    comm = np.asarray(h.comm[k], bool)
    i, j = np.nonzero(np.triu(comm, 1))
    if len(i):
        ax.add_collection(LineCollection(np.stack([pos[i], pos[j]], 1), colors=[colours[a] for a in i],
                                         linewidths=0.5, zorder=2, gid="links"))
    tpos = np.asarray(h.target_pos[k], np.float64)
    on = np.asarray(h.target_active[k], bool)
    dot = dict(s=SWARM_DOT_PT ** 2, linewidths=0, clip_on=False, zorder=5)
    groups = ((tpos[~on], CAUGHT, "caught"), (tpos[on], MOUSE, "mice"), (pos, AGENT, "agents"))
    for xy, colour, name in groups:
        if len(xy):
            ax.scatter(xy[:, 0], xy[:, 1], c=_hex(colour), gid=name, **dot)


def _ranges_links_bodies(ax, env, h: HostTrajectory, k: int, pos: np.ndarray, colours: list[str],
                         floor) -> None:
    """Ranges, links, trails, mice and agents (ids up to :data:`LABELS_UP_TO`) of one panel."""
    from matplotlib.patches import Circle

    cfg = env.cfg
    for i, (p, c) in enumerate(zip(pos, colours, strict=True)):
        if env.obs_radius > 0:
            disc = ax.add_patch(Circle(p, float(env.obs_radius), fc=c, alpha=0.13, lw=0, zorder=1,
                                       gid=f"obs:{i}"))
            disc.set_clip_path(floor)  # ranges end at the walls
        if env.comm_radius > 0:
            ring = ax.add_patch(Circle(p, float(env.comm_radius), fill=False, ec=c, lw=0.9, ls=(0, (3, 2)),
                                       zorder=1.2, gid=f"comm:{i}"))
            ring.set_clip_path(floor)
    comm = np.asarray(h.comm[k], bool)
    for i, j in zip(*np.nonzero(np.triu(comm, 1)), strict=True):
        ax.plot(*zip(pos[i], pos[j], strict=True), color=colours[i], lw=2.4, solid_capstyle="round", zorder=2,
                gid=f"link:{i}-{j}")
    _trails(ax, h, k, lambda p: np.asarray(p, np.float64))
    mr = float(getattr(cfg, "mouse_radius", 0.08))
    tpos = np.asarray(h.target_pos[k], np.float64)
    for m, (p, on) in enumerate(zip(tpos, h.target_active[k], strict=True)):
        ax.add_patch(Circle(p, mr, fc=_hex(MOUSE if on else CAUGHT), ec="white", lw=0.5, zorder=3,
                            gid=f"mouse:{m}" if on else f"caught:{m}"))
        if not on:
            ax.plot([p[0]], [p[1]], marker="x", color="black", ms=4, mew=1.2, zorder=3.5)
    cr = float(getattr(cfg, "cat_radius", 0.1))
    ids = len(pos) <= LABELS_UP_TO
    for i, (p, c) in enumerate(zip(pos, colours, strict=True)):
        ax.add_patch(Circle(p, cr, fc=_hex(AGENT), ec=c, lw=1.2, zorder=4, gid=f"agent:{i}", clip_on=False))
        if ids:
            ax.text(p[0], p[1], str(i), color="white", ha="center", va="center", fontsize=6, zorder=4.5,
                    gid=f"id:{i}")


def legend_handles(env) -> list[Any]:
    """The still's legend entries (matplotlib handles with labels) for ``env``'s task."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from swarm_bench.rendering.draw import COMPONENT
    from swarm_bench.rendering.grid import has_trees

    inner = getattr(env, "unwrapped", env)
    grid = env.metric != "euclidean"
    swarm = not grid and swarm_style(env.num_agents)  # what _swarm_panel draws, nothing more
    c0 = _hex(COMPONENT[0])
    dot = dict(ls="none", markersize=7, markeredgecolor="white")
    ids = grid or env.num_agents <= LABELS_UP_TO
    out = [Line2D([], [], marker="o", markerfacecolor=_hex(AGENT), label="agent (id)" if ids else "agent",
                  **dot)]
    if has_trees(inner):
        out += [Line2D([], [], marker="s", markerfacecolor=_hex(TREE), label="tree (strength)", **dot),
                Line2D([], [], marker="s", markerfacecolor=_hex(CAUGHT), markersize=4, ls="none",
                       label="cut tree")]
    else:
        shape = "^" if grid else "o"
        caught = (Line2D([], [], marker="o", markerfacecolor=_hex(CAUGHT), label="caught mouse", **dot)
                  if swarm else Line2D([], [], marker="x", color="black", markerfacecolor=_hex(CAUGHT),
                                       ls="none", label="caught mouse"))
        out += [Line2D([], [], marker=shape, markerfacecolor=_hex(MOUSE), label="mouse", **dot), caught]
    if getattr(getattr(inner, "cfg", None), "n_obstacles", 0):
        out.append(Patch(fc="0.62", ec="0.35", label="obstacle"))
    if swarm:
        return out + [Line2D([], [], color=c0, lw=0.8, label="link (colour = component)")]
    out += [Patch(fc=c0, alpha=0.25, label="observation " + ("window" if grid else "radius")),
            Line2D([], [], color=c0, lw=1.0, ls=(0, (3, 2)), label="communication " +
                   ("window" if grid else "radius")),
            Line2D([], [], color=c0, lw=2.4, label="link (colour = component)"),
            Line2D([], [], color=_hex(trail_shade(AGENT, 0.3)), lw=1.1, label=f"trail ({TRAIL_STEPS} steps)")]
    return out


def still_figure(env, h: HostTrajectory, frames: Sequence[int] | None = None, ncols: int = STILL_COLUMNS,
                 title: str | None = None):
    """The still :class:`~matplotlib.figure.Figure`: one panel per frame index of ``frames``
    (default :func:`still_indices`), ``ncols`` per row, one legend below."""
    from swarm_bench.figures.style import new_figure, paper_style

    inner = getattr(env, "unwrapped", env)
    idx = still_indices(len(h.t)) if frames is None else np.asarray(frames, int)
    n = len(idx)
    ncols = max(1, min(ncols, n))
    nrows = -(-n // ncols)
    draw = _continuous_panel if env.metric == "euclidean" else _grid_panel
    with paper_style():
        fig = new_figure(2.3 * ncols + 0.2, 2.45 * nrows + 0.75)
        fig.set_layout_engine("constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for ax in axes[n:]:
            ax.remove()
        for p, (ax, k) in enumerate(zip(axes, idx, strict=False)):
            ax.set_gid(f"panel:{p}")
            draw(ax, inner, h, int(k))
            ax.set_aspect("equal")
            ax.set_axis_off()
            ret = h.team_return[k]
            text = f"step {int(h.t[k])}" + ("" if np.isnan(ret) else f", team return {ret:.1f}")
            left = int(np.asarray(h.target_active[k]).sum())
            ax.set_title(f"{text}\n{left}/{h.target_active.shape[1]} targets left", fontsize=8)
        handles = legend_handles(env)
        fig.legend(handles=handles, loc="outside lower center", ncol=min(4, len(handles)))
        fig.suptitle(title or env.task_id)
    return fig


def write_still(path: str | Path, env, h: HostTrajectory, frames: Sequence[int] | None = None,
                title: str | None = None) -> Path:
    """Draw :func:`still_figure` and write it atomically to ``path`` (``.png``, ``.svg``, ``.pdf``)."""
    from swarm_bench.figures.style import save_figure

    return save_figure(still_figure(env, h, frames, title=title), path)[0]
