"""Leaderboard plots as deterministic PNG bytes (matplotlib Agg, no pyplot, no global backend).

Style and determinism: the shared paper style of every swarm-bench figure
(:func:`swarm_bench.figures.style.paper_style`: matplotlib's defaults underneath, so any
user matplotlibrc is ignored, the colour-blind-safe palette, a fixed ``svg.hashsalt``),
fixed figure size and dpi and ``metadata={"Software": None}`` (no version string in the
file); the same entries give byte-identical PNGs on the same matplotlib / FreeType build.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from typing import Any

_TIER_COLOURS = {"baseline": "#0969da", "verified": "#1a7f37", "reported": "#9a6700"}
_LABEL_CHARS = 40


def plot_label(name: str) -> str:
    """A method name made safe for a matplotlib label: ``$`` escaped (no mathtext), short."""
    text = " ".join(str(name).split())
    if len(text) > _LABEL_CHARS:
        text = text[: _LABEL_CHARS - 1] + "\u2026"
    return text.replace("$", r"\$")


def _render(draw: Callable[[Any], None], width: float, height: float) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from swarm_bench.figures.style import paper_style

    with paper_style():  # the style of the learning curves and experiment figures
        fig = Figure(figsize=(width, height), dpi=100)
        FigureCanvasAgg(fig)
        draw(fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def entry_label(e: Mapping[str, Any]) -> str:
    """``"1. IPPO"`` for a ranked entry, ``"unverified: Mine"`` for a claim nobody checked."""
    head = f"{e['rank']}. " if e.get("rank") is not None else "unverified: "
    return head + plot_label(e["method"]["name"])


def plot_aggregate(board_name: str, entries: Sequence[Mapping[str, Any]]) -> bytes:
    """PNG: aggregate IQM of every entry (rank order, top = best) with its 95% interval."""
    n = len(entries)

    def draw(fig: Any) -> None:
        ax = fig.add_subplot(1, 1, 1)
        if not n:
            ax.text(0.5, 0.5, "no entries yet", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            return
        for i, e in enumerate(entries):
            y = n - 1 - i
            iqm, (lo, hi) = e["aggregate"]["iqm"], e["aggregate"]["ci"]
            ax.errorbar([iqm], [y], xerr=[[iqm - lo], [hi - iqm]], fmt="o", capsize=4,
                        color=_TIER_COLOURS.get(e["tier"], "black"))
        ax.set_yticks(range(n))
        ax.set_yticklabels([entry_label(e) for e in reversed(entries)])
        for x, what in ((0.0, "random"), (1.0, "reference")):
            ax.axvline(x, color="0.6", linestyle="--", linewidth=1)
            ax.text(x, n - 0.45, what, color="0.4", ha="center", va="bottom", fontsize=8)
        ax.set_ylim(-0.6, n - 0.2)
        ax.set_xlabel("aggregate IQM of normalised score (95% stratified bootstrap CI)")
        ax.set_title(f"{plot_label(board_name)}: aggregate IQM")
        fig.tight_layout()

    return _render(draw, 8.0, 1.6 + 0.4 * max(n, 1))


def plot_profiles(board_name: str, entries: Sequence[Mapping[str, Any]],
                  profiles: Sequence[Mapping[str, Any]]) -> bytes:
    """PNG: performance profile (fraction of seed x task scores > tau) of every entry, with bands."""

    def draw(fig: Any) -> None:
        ax = fig.add_subplot(1, 1, 1)
        if not entries:
            ax.text(0.5, 0.5, "no entries yet", ha="center", va="center", transform=ax.transAxes)
            ax.set_axis_off()
            return
        for e, p in zip(entries, profiles, strict=True):
            # A profile is a step function of tau (fraction strictly above tau): draw it as steps.
            (line,) = ax.plot(p["taus"], p["profile"], drawstyle="steps-post",
                              label=entry_label(e))
            ax.fill_between(p["taus"], p["low"], p["high"], step="post", color=line.get_color(), alpha=0.15,
                            linewidth=0)
        for x in (0.0, 1.0):
            ax.axvline(x, color="0.6", linestyle="--", linewidth=1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("normalised score threshold tau (0 = random, 1 = reference)")
        ax.set_ylabel("fraction of seed x task scores > tau")
        ax.set_title(f"{plot_label(board_name)}: performance profiles (95% bands)")
        ax.legend(loc="lower left", fontsize=8)
        fig.tight_layout()

    return _render(draw, 8.0, 5.0)
