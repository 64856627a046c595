"""The paper style of every swarm-bench figure, and writing figures as PNG, SVG and PDF.

Matplotlib only through :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot
state, and the user's backend and ``matplotlibrc`` are never changed (the style is
applied inside :func:`matplotlib.rc_context`, on top of matplotlib's defaults, so a
user's rc file cannot change a figure either). Files are deterministic: no version
string or date in them (``metadata``), a fixed ``svg.hashsalt``, text kept as text in
SVG (``svg.fonttype = "none"``: small files that a paper's editor can restyle) and as
TrueType in PDF (``pdf.fonttype = 42``, what journals ask for).
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from swarm_bench.core.io import atomic_write_bytes

#: Formats :func:`save_figure` writes; the first is what Markdown reports embed.
FORMATS = ("png", "svg", "pdf")
#: PNG resolution (dots per inch): 200 keeps 3.3-inch panels readable on a screen.
PNG_DPI = 200
#: rcParams of the paper style (on top of matplotlib's defaults).
PAPER_RC: dict[str, Any] = {
    "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9, "xtick.labelsize": 8,
    "ytick.labelsize": 8, "legend.fontsize": 8, "figure.titlesize": 10,
    "axes.spines.top": False, "axes.spines.right": False, "axes.grid": True,
    "grid.alpha": 0.25, "grid.linewidth": 0.6, "lines.linewidth": 1.6, "axes.linewidth": 0.8,
    "legend.frameon": False, "savefig.bbox": "tight", "savefig.pad_inches": 0.03,
    "svg.fonttype": "none", "svg.hashsalt": "swarm-bench", "pdf.fonttype": 42,
    "text.usetex": False,
}
#: Colour-blind-safe qualitative palette (Okabe and Ito), one colour per curve.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")
#: Reference-line styles: the scripted policies every curve is held against.
REFERENCE_STYLE = {"greedy": {"color": "0.25", "ls": (0, (5, 2)), "lw": 1.1},
                   "random": {"color": "0.55", "ls": (0, (1, 1.5)), "lw": 1.1}}


def _rc() -> dict[str, Any]:
    from cycler import cycler

    return {**PAPER_RC, "axes.prop_cycle": cycler(color=list(PALETTE))}  # colour-blind-safe


@contextlib.contextmanager
def paper_style() -> Iterator[None]:
    """Context in which figures are drawn and saved in the paper style (module docstring)."""
    import matplotlib

    with matplotlib.rc_context():
        matplotlib.rcdefaults()
        matplotlib.rcParams.update(_rc())
        yield


def new_figure(width: float, height: float):
    """A :class:`~matplotlib.figure.Figure` of ``width`` x ``height`` inches on an Agg canvas.

    Call it (and draw) inside :func:`paper_style`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def figure_bytes(fig, fmt: str) -> bytes:
    """``fig`` encoded as ``fmt`` (``png``, ``svg`` or ``pdf``), without dates or versions."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; choose from {', '.join(FORMATS)}")
    meta = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
            "pdf": {"CreationDate": None, "Creator": None, "Producer": None}}[fmt]
    buf = io.BytesIO()
    with paper_style():
        fig.savefig(buf, format=fmt, dpi=PNG_DPI, metadata=meta)
    return buf.getvalue()


def save_figure(fig, path: str | Path, formats: Sequence[str] | None = None) -> list[Path]:
    """Write ``fig`` atomically; returns the paths written.

    ``path`` with a suffix (``.png``, ``.svg``, ``.pdf``) writes that one file; without
    one (a stem such as ``figures/agents``) it writes ``stem.<fmt>`` for every format of
    ``formats`` (default: all of :data:`FORMATS`).
    """
    path = Path(path)
    suffix = path.suffix.lower().lstrip(".")
    if suffix:
        if suffix not in FORMATS:
            raise ValueError(f"cannot write a figure to {path}: the name must end in "
                             f"{', '.join('.' + f for f in FORMATS)}")
        if formats is not None:
            raise ValueError(f"{path} names its format already; pass a stem to write several formats")
        targets = [(path, suffix)]
    else:
        targets = [(path.with_name(f"{path.name}.{f}"), f) for f in (formats or FORMATS)]
    out = []
    for p, f in targets:
        atomic_write_bytes(p, figure_bytes(fig, f))
        out.append(p)
    return out


def human_number(x: float, _pos: Any = None) -> str:
    """A tick label people read at a glance: 0, 500, 50k, 1.5M, 2B (also negative)."""
    if not math.isfinite(x):
        return ""
    sign, a = ("-" if x < 0 else ""), abs(float(x))
    for scale, unit in ((1e9, "B"), (1e6, "M"), (1e3, "k")):
        if a >= scale:
            v = a / scale
            text = f"{v:.1f}".rstrip("0").rstrip(".") if v < 10 else f"{v:.0f}"
            return f"{sign}{text}{unit}"
    text = f"{a:.2f}".rstrip("0").rstrip(".") if a < 10 else f"{a:.0f}"
    return "0" if text == "0" else f"{sign}{text}"


def human_steps_axis(axis) -> None:
    """Label ``axis`` (an ``ax.xaxis``) with :func:`human_number` ticks."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    axis.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    axis.set_major_formatter(FuncFormatter(human_number))
