"""Shared 2-D drawing pieces (Pillow): colours, fonts, the side panel with step, return and legend.

Every task's frame is ``[board | side panel]`` (plus a belief panel for belief runs); the
side panel is drawn here for all of them, so text and legend look the same everywhere.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from swarm_bench.rendering.deps import need

#: Colours (RGB 0-255) shared by every renderer.
AGENT = (40, 90, 220)
MOUSE = (220, 70, 50)
TREE = (30, 130, 50)
CAUGHT = (100, 100, 100)
BACKGROUND = (250, 250, 248)
GRIDLINE = (215, 215, 215)
TEXT = (30, 30, 30)
#: Communication components cycle through these (tab10 without blue, red, green and grey,
#: which mark agents and targets).
COMPONENT = ((255, 127, 14), (148, 103, 189), (23, 190, 207), (188, 189, 34), (227, 119, 194),
             (140, 86, 75), (255, 187, 120), (197, 176, 213), (158, 218, 229), (219, 219, 141))
#: Continuous frames: agents up to which each cat's id is drawn (more only cover the arena).
LABELS_UP_TO = 32
#: From this many agents on, continuous frames use the swarm style (:func:`swarm_style`).
SWARM_FROM = 128
#: Smallest body glyph of the swarm style, pixels of radius (a 0.1 m cat in a 64 m arena is
#: under one pixel at 480 px).
MIN_DOT_PX = 1.5
#: Steps of history a trail shows behind each cat and each mouse still running (frames and
#: stills; not in the swarm style, where a thousand trails would only grey the arena).
TRAIL_STEPS = 8


def swarm_style(n_agents: int) -> bool:
    """True when continuous frames of ``n_agents`` cats use the swarm style: no observation
    discs or range rings (hundreds overlap into noise), links 1-2 px wide, no ids, every cat
    and mouse a dot of at least :data:`MIN_DOT_PX` pixels (rendering.arena; frames.legend
    lists only what is drawn)."""
    return int(n_agents) >= SWARM_FROM


def component_colour(label: int) -> tuple[int, int, int]:
    """Colour of communication component ``label`` (cycles after 10 components)."""
    return COMPONENT[int(label) % len(COMPONENT)]


def component_colours(components: np.ndarray) -> np.ndarray:
    """``[n, 3]`` uint8 colour of each agent's component, ``components`` ``[n]`` int labels.

    Labels are renumbered by first appearance so one frame's groups get distinct colours
    even when their labels (smallest member index) are far apart.
    """
    _, first = np.unique(np.asarray(components), return_inverse=True)
    return np.array([component_colour(k) for k in first.ravel()], np.uint8).reshape(-1, 3)


@functools.lru_cache(maxsize=16)
def font(px: int):
    """Pillow's bundled sans font at ``px`` pixels (the bitmap default on Pillow < 10.1)."""
    image_font = need("PIL.ImageFont", "drawing frames")
    try:
        return image_font.load_default(size=px)
    except TypeError:  # Pillow < 10.1: fixed-size bitmap font
        return image_font.load_default()


@dataclasses.dataclass(frozen=True)
class LegendItem:
    """One legend row: a ``shape`` (circle, triangle, square, disc, line, dashed, trail,
    cross, scale, none) of ``colour``; ``length_px`` is the bar length of a ``scale`` row."""

    label: str
    shape: str
    colour: tuple[int, int, int]
    length_px: float = 0.0


def trail_shade(colour, age: float) -> tuple[int, int, int]:
    """A trail's colour: ``colour`` faded toward the background, the more the older the
    segment (``age`` 0 = newest, 1 = oldest), so the direction of motion reads at a glance."""
    w = 0.85 - 0.5 * float(np.clip(age, 0.0, 1.0))
    return tuple(int(round(w * c + (1 - w) * b)) for c, b in zip(colour, BACKGROUND, strict=True))


def draw_trails(d, paths: np.ndarray, colour, width: int, stop_px: float = 0.0) -> None:
    """Draw each body's recent path on ImageDraw ``d``.

    Args:
        paths: ``[L, k, 2]`` pixel positions of ``k`` bodies over ``L`` frames, oldest first
            (nothing is drawn for ``L < 2``).
        colour: the bodies' RGB colour; segments are shaded by :func:`trail_shade`.
        width: line width in pixels.
        stop_px: the newest segment ends this many pixels short of the body's centre, so the
            trail leads up to the body without drawing over it.
    """
    paths = np.asarray(paths, np.float64)
    n_seg = len(paths) - 1
    if n_seg < 1:
        return
    end = paths[-1].copy()
    step = paths[-1] - paths[-2]
    dist = np.linalg.norm(step, axis=-1, keepdims=True)
    end -= step / np.maximum(dist, 1e-9) * np.minimum(dist, stop_px)
    for s in range(n_seg):  # host-side drawing: a few segments per body
        a, b = paths[s], (end if s == n_seg - 1 else paths[s + 1])
        shade = trail_shade(colour, (n_seg - 1 - s) / max(n_seg - 1, 1))
        for (x0, y0), (x1, y1) in zip(a, b, strict=True):
            if abs(x1 - x0) + abs(y1 - y0) > 0.5:  # a body that stood still leaves no dot
                d.line((x0, y0, x1, y1), fill=shade, width=width)


def dash_shade(colour) -> tuple[int, int, int]:
    """The darker shade communication rings are dashed in: at the default radii
    (``comm_radius == obs_radius``) the dashes lie on the observation disc's outline, drawn
    in the component colour itself, and must still stand out from it."""
    return tuple(int(v * 0.45) for v in colour)


def scale_metres(extent: float, fraction: float = 0.2) -> float:
    """The longest 1, 2 or 5 x 10^k metres not above ``fraction`` of ``extent`` metres
    (the scale bar's length)."""
    top = max(float(extent) * fraction, 1e-9)
    k = math.floor(math.log10(top))
    return max(m * 10.0 ** k for m in (1, 2, 5) if m * 10.0 ** k <= top)


def draw_shape(d, shape: str, cx: float, cy: float, r: float, colour, outline=None, width: int = 1) -> None:
    """Draw a marker ``shape`` of radius ``r`` pixels centred at ``(cx, cy)`` on ImageDraw ``d``."""
    box = (cx - r, cy - r, cx + r, cy + r)
    if shape == "circle":
        d.ellipse(box, fill=colour, outline=outline, width=width)
    elif shape == "triangle":
        d.polygon([(cx, cy - r), (cx + r, cy + 0.8 * r), (cx - r, cy + 0.8 * r)], fill=colour,
                  outline=outline)
    elif shape == "square":
        d.rectangle(box, fill=colour, outline=outline, width=width)
    elif shape == "disc":  # a translucent area (observation range)
        d.ellipse(box, fill=tuple(colour) + (60,), outline=tuple(colour) + (200,), width=2)
    elif shape == "line":
        d.line((cx - r, cy, cx + r, cy), fill=colour, width=max(3, int(r / 2)))
    elif shape == "dashed":  # a range's dashed outline (communication), in the rings' shade
        for k in range(3):
            x0 = cx - r + k * (2 * r / 3)
            d.line((x0, cy, x0 + r / 3, cy), fill=dash_shade(colour), width=max(1, int(r / 3)))
    elif shape == "trail":  # a recent path: fading toward the past (left)
        for k in range(3):
            x0 = cx - r + k * (2 * r / 3)
            d.line((x0, cy, x0 + 2 * r / 3, cy), fill=trail_shade(colour, 1 - k / 2), width=2)
    elif shape == "cross":  # a caught mouse: grey body, black cross
        d.ellipse(box, fill=colour)
        d.line((cx - r, cy - r, cx + r, cy + r), fill=(0, 0, 0), width=max(2, int(r / 3)))
        d.line((cx - r, cy + r, cx + r, cy - r), fill=(0, 0, 0), width=max(2, int(r / 3)))
    elif shape == "none":  # a text-only legend row
        return
    else:
        raise ValueError(f"unknown legend shape {shape!r}")


def side_panel(height: int, width: int, lines: list[str], legend: list[LegendItem]) -> np.ndarray:
    """``[height, width, 3]`` uint8 panel: status ``lines`` on top, then the ``legend`` rows."""
    image = need("PIL.Image", "drawing frames")
    draw = need("PIL.ImageDraw", "drawing frames")
    im = image.new("RGB", (width, height), BACKGROUND)
    d = draw.Draw(im, "RGBA")
    px = max(10, height // 28)
    f = font(px)
    y = px // 2
    for text in lines:
        d.text((px // 2, y), text, fill=TEXT, font=f)
        y += int(px * 1.4)
    y += px // 2
    r = px * 0.45
    for item in legend:
        if item.shape == "scale":  # a bar of the board's metres, end ticks, its length beside it
            x0, x1, yc = px // 2, px // 2 + item.length_px, y + px * 0.6
            d.line((x0, yc, x1, yc), fill=item.colour, width=2)
            for x in (x0, x1):
                d.line((x, yc - r, x, yc + r), fill=item.colour, width=2)
            d.text((x1 + r, y), item.label, fill=TEXT, font=f)
        else:
            draw_shape(d, item.shape, px // 2 + r, y + px * 0.6, r, item.colour)
            d.text((px // 2 + 3 * r, y), item.label, fill=TEXT, font=f)
        y += int(px * 1.4)
    return np.asarray(im)


def status_lines(task_id: str, t: int, team_return: float | None, extra: str = "") -> list[str]:
    """The panel's text rows: task, step and (when known) the team return so far."""
    lines = [task_id, f"step {t}"]
    if team_return is not None:
        lines.append(f"team return {team_return:.1f}")
    if extra:
        lines.append(extra)
    return lines


@dataclasses.dataclass(frozen=True)
class ArenaMap:
    """Top-down pixel mapping of a square arena ``[0, L]^2`` (metres, y up) to an image.

    The view is the arena plus ``pad`` metres on every side (the scene's walls are 0.1 m
    thick), centred on the arena, ``size`` pixels square; the MuJoCo renderer sets its
    orthographic top camera to the same view, so overlays drawn with this map line up
    with MuJoCo's pixels.
    """

    world: float
    size: int
    pad: float = 0.1

    @property
    def extent(self) -> float:
        """Metres shown across the image."""
        return self.world + 2 * self.pad

    def to_pixel(self, xy) -> np.ndarray:
        """``[..., 2]`` (x, y) metres -> ``[..., 2]`` (column, row) pixel coordinates (floats)."""
        xy = np.asarray(xy, np.float64)
        s = self.size / self.extent
        col = (xy[..., 0] - self.world / 2) * s + self.size / 2
        row = self.size / 2 - (xy[..., 1] - self.world / 2) * s
        return np.stack([col, row], axis=-1)

    def metres(self, length: float) -> float:
        """A length in metres as pixels."""
        return float(length) * self.size / self.extent
