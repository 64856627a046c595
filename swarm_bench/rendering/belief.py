"""Pictures of what one agent believes (belief-wrapped tasks), drawn beside the truth.

- Gaussian beliefs (continuous arena): for every entity the agent tracks, its mean and
  the 95% ellipse of its covariance (:data:`~swarm_bench.belief.gaussian.CHI2_95_2D`),
  cats blue and mice red, faded by the believed probability of being caught; the
  agent's own observation disc for reference. Same pixel mapping as the arena view.
- Categorical beliefs (grids): a heat map of the expected number of uncaught targets
  per cell, ``sum_e (1 - caught[e]) * prob[e, cell]``, with the agent's window outlined
  and its believed positions of the other agents as blue rings (ring width ~ probability).
"""

from __future__ import annotations

import numpy as np

from swarm_bench.belief.gaussian import CHI2_95_2D
from swarm_bench.rendering.deps import need
from swarm_bench.rendering.draw import AGENT, BACKGROUND, GRIDLINE, MOUSE, TEXT, ArenaMap, font

#: Points of a drawn ellipse.
_ELLIPSE_POINTS = 64


def ellipse_points(mean: np.ndarray, cov: np.ndarray, chi2: float = CHI2_95_2D,
                   k: int = _ELLIPSE_POINTS) -> np.ndarray:
    """``[k, 2]`` points (same units as ``mean`` ``[2]``) on the ``chi2`` Mahalanobis contour
    of ``N(mean, cov)``, ``cov`` ``[2, 2]`` (its 95% ellipse by default)."""
    vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
    radii = np.sqrt(np.maximum(vals, 0.0) * chi2)
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    unit = np.stack([np.cos(ang), np.sin(ang)], -1)
    return mean + (unit * radii) @ vecs.T


def gaussian_panel(env, size: int, agent: int, mean: np.ndarray, cov: np.ndarray, caught: np.ndarray,
                   agent_pos: np.ndarray) -> np.ndarray:
    """``[size, size, 3]`` uint8: agent ``agent``'s Gaussian belief over all entities.

    ``mean`` ``[E, 2]`` m, ``cov`` ``[E, 2, 2]`` m^2, ``caught`` ``[E]`` (this agent's rows of
    :class:`~swarm_bench.belief.gaussian.GaussianBelief`; entities are agents then
    targets), ``agent_pos`` ``[n, 2]`` true agent positions (m).
    """
    image = need("PIL.Image", "drawing belief frames")
    draw = need("PIL.ImageDraw", "drawing belief frames")
    amap = ArenaMap(float(env.world_size), size)
    n = env.num_agents
    im = image.new("RGB", (size, size), BACKGROUND)
    lo, hi = amap.to_pixel([0.0, 0.0]), amap.to_pixel([amap.world, amap.world])
    box = (int(round(lo[0])), int(round(hi[1])), int(round(hi[0])), int(round(lo[1])))
    # Everything believed is drawn on its own layer and clipped to the arena: an entity not
    # seen for long has an ellipse far wider than the arena, which would otherwise spill
    # over the walls, the title and (in a video) the panel beside this one.
    layer = image.new("RGBA", (size, size), (0, 0, 0, 0))
    d = draw.Draw(layer, "RGBA")
    c = amap.to_pixel(agent_pos[agent])
    r = amap.metres(env.obs_radius)
    d.ellipse((c[0] - r, c[1] - r, c[0] + r, c[1] + r), fill=AGENT + (25,), outline=AGENT + (120,), width=2)
    dot = max(2.0, size / 160)
    for e in range(len(mean)):  # host-side drawing of one agent's few entities
        colour = AGENT if e < n else MOUSE
        alive = float(np.clip(1.0 - caught[e], 0.0, 1.0))
        pts = amap.to_pixel(ellipse_points(mean[e], cov[e]))
        # Wide ellipses (entities not seen for a while) get a fainter fill, so they do not
        # hide the sharp ones; the outline keeps their extent readable.
        spread = float(np.sqrt(max(np.linalg.det(cov[e]), 0.0)) ** 0.5) / max(env.obs_radius, 1e-6)
        fill = int(70 * alive * min(1.0, 0.25 / max(spread, 1e-6)))
        d.polygon([tuple(p) for p in pts], fill=colour + (fill,), outline=colour + (int(60 + 195 * alive),))
        p = amap.to_pixel(mean[e])
        d.ellipse((p[0] - dot, p[1] - dot, p[0] + dot, p[1] + dot), fill=colour + (int(60 + 195 * alive),))
    mask = image.new("L", (size, size), 0)
    draw.Draw(mask).rectangle(box, fill=255)
    clipped = image.new("RGBA", (size, size), (0, 0, 0, 0))
    clipped.paste(layer, (0, 0), mask)
    im = image.alpha_composite(im.convert("RGBA"), clipped).convert("RGB")
    d = draw.Draw(im, "RGBA")
    d.rectangle(box, outline=GRIDLINE, width=3)
    _title(d, size, f"belief of agent {agent} (95% ellipses)")
    _gaussian_legend(d, size, box)
    return np.asarray(im)


def _gaussian_legend(d, size: int, box: tuple[int, int, int, int]) -> None:
    """One line under the arena: what the colours, ellipses, dots and disc mean."""
    f = font(max(9, size // 40))
    y = min(size - max(9, size // 40) - 2, box[3] + 3)
    x = box[0]
    for colour, text in ((AGENT, "cats"), (MOUSE, "mice")):
        d.rectangle((x, y + 2, x + 8, y + 10), fill=colour)
        d.text((x + 11, y), text, fill=TEXT, font=f)
        x += 11 + int(d.textlength(text, font=f)) + 10
    d.text((x, y), "95% ellipse, mean dot; disc: own view", fill=TEXT, font=f)


def categorical_panel(env, size: int, agent: int, prob: np.ndarray, caught: np.ndarray,
                      agent_pos: np.ndarray) -> np.ndarray:
    """``[size, size, 3]`` uint8: agent ``agent``'s categorical belief as a heat map.

    ``prob`` ``[E, G*G]`` and ``caught`` ``[E]`` are this agent's rows of
    :class:`~swarm_bench.belief.categorical.CategoricalBelief` (entities: agents then
    targets), ``agent_pos`` ``[n, 2]`` the true (row, col) agent cells.
    """
    image = need("PIL.Image", "drawing belief frames")
    draw = need("PIL.ImageDraw", "drawing belief frames")
    g = int(env.world_size)
    n = env.num_agents
    px = size / g
    heat = np.sum((1.0 - caught[n:, None]) * prob[n:], axis=0).reshape(g, g)  # expected targets/cell
    scale = max(float(heat.max()), 1e-6)
    im = image.new("RGB", (size, size), BACKGROUND)
    d = draw.Draw(im, "RGBA")
    f = font(max(9, round(px * 0.2)))
    for r in range(g):  # host-side: one rectangle per cell
        for c in range(g):
            w = heat[r, c] / scale
            colour = tuple(int(BACKGROUND[k] + (MOUSE[k] - BACKGROUND[k]) * w) for k in range(3))
            d.rectangle((c * px, r * px, (c + 1) * px - 1, (r + 1) * px - 1), fill=colour, outline=GRIDLINE)
            d.text(((c + 0.5) * px, (r + 0.85) * px), f"{heat[r, c]:.2f}", fill=TEXT, font=f, anchor="mm")
    others = prob[:n]
    for j in range(n):
        if j == agent:
            continue
        for cell in np.flatnonzero(others[j] > 0.05):
            r, c = divmod(int(cell), g)
            rad = px * 0.25
            cx, cy = (c + 0.5) * px, (r + 0.45) * px
            d.ellipse((cx - rad, cy - rad, cx + rad, cy + rad), outline=AGENT + (255,),
                      width=max(1, round(6 * float(others[j, cell]))))
    row, col = np.rint(agent_pos[agent]).astype(int)
    rr = int(env.obs_radius)
    d.rectangle((max(col - rr, 0) * px, max(row - rr, 0) * px, min(col + rr + 1, g) * px - 1,
                 min(row + rr + 1, g) * px - 1), outline=AGENT + (255,), width=3)
    _title(d, size, f"belief of agent {agent}: expected targets per cell")
    return np.asarray(im)


def _title(d, size: int, text: str) -> None:
    d.text((size // 2, 4), text, fill=TEXT, font=font(max(11, size // 26)), anchor="ma")
