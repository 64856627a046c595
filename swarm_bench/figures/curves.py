"""Sample-efficiency curves: one function for a run, a comparison of runs and an experiment.

:func:`sample_efficiency_figure` draws a grid of :class:`Panel` s; every panel holds
:class:`Curve` s (one per run, algorithm or policy) and horizontal reference lines (the
greedy and random scripted policies on the same evaluation keys). Every curve is an
estimate over training seeds at each env step with its 95% percentile-bootstrap
interval over seeds:

- ``"iqm"`` (default, rliable's recommendation): the interquartile mean of the seeds'
  values (:func:`swarm_bench.stats.aggregate_iqm_ci`, one column per step; with fewer
  than 4 seeds nothing is trimmed and the IQM is the mean);
- ``"mean"``: the mean over seeds (:func:`swarm_bench.stats.bootstrap_ci`, seeds
  resampled).

Which one, and how many seeds each curve has, is written on the figure. A point where
some seed has no value (NaN: no episode ended in that chunk, an evaluation not done
yet) is left out, so every point of a curve counts all its seeds. With one seed there is
no interval over seeds, and the legend says so. Env-step ticks read 50k, 1M.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarm_bench.figures.style import REFERENCE_STYLE, human_steps_axis, new_figure, paper_style

#: Estimators a curve can show, and how the figure names them.
ESTIMATORS = {"iqm": "IQM", "mean": "mean"}
#: Bootstrap replicates per curve point (curves are for looking; tables use more).
CURVE_BOOT = 1000


@dataclasses.dataclass(frozen=True)
class Curve:
    """One learning curve: ``per_seed [n_seeds, K]`` values at ``steps [K]`` env steps per seed.

    NaN marks a missing value (that step is left out of the curve).
    """

    label: str
    steps: np.ndarray
    per_seed: np.ndarray

    def __post_init__(self):
        steps = np.asarray(self.steps, np.float64).reshape(-1)
        vals = np.asarray(self.per_seed, np.float64)
        if vals.ndim != 2 or vals.shape[1] != steps.size:
            raise ValueError(f"curve {self.label!r}: per_seed must be [n_seeds, {steps.size}] (one column "
                             f"per step), got shape {vals.shape}")
        object.__setattr__(self, "steps", steps)
        object.__setattr__(self, "per_seed", vals)

    @property
    def n_seeds(self) -> int:
        """Seeds of the curve (rows of ``per_seed``)."""
        return int(self.per_seed.shape[0])


@dataclasses.dataclass(frozen=True)
class Panel:
    """One axes of a figure: a ``title``, its curves and ``{policy name: team return}`` references."""

    title: str
    curves: Sequence[Curve]
    references: Mapping[str, float] = dataclasses.field(default_factory=dict)


def curve_band(per_seed: Any, estimator: str = "iqm", n_boot: int = CURVE_BOOT, seed: int = 0,
               alpha: float = 0.05) -> dict[str, np.ndarray]:
    """Estimate and interval over seeds at every step of ``per_seed [n_seeds, K]``.

    Returns ``{"keep": bool [K], "mid", "lo", "hi": [k]}`` for the ``k`` steps kept (no
    NaN in any seed). With one seed ``lo == hi == mid`` (no interval over seeds).
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}")
    from swarm_bench import stats

    vals = np.asarray(per_seed, np.float64)
    keep = np.all(np.isfinite(vals), axis=0) if vals.size else np.zeros(vals.shape[1], bool)
    v = vals[:, keep]
    if v.shape[1] == 0:
        empty = np.zeros(0)
        return {"keep": keep, "mid": empty, "lo": empty, "hi": empty}
    if estimator == "iqm":
        r = stats.aggregate_iqm_ci(v, n_boot=n_boot, seed=seed, alpha=alpha)
        mid = np.array(r["task_iqm"])
        lo, hi = np.array(r["task_ci"]).T
    else:
        mid = v.mean(axis=0)
        lo, hi = np.array([stats.bootstrap_ci(v[:, [k]], "mean", n_boot=n_boot, seed=seed, alpha=alpha,
                                              resample_episodes=False) for k in range(v.shape[1])]).T
    if v.shape[0] == 1:
        lo = hi = mid
    return {"keep": keep, "mid": mid, "lo": np.asarray(lo), "hi": np.asarray(hi)}


def _finite(values: Sequence[np.ndarray]) -> np.ndarray:
    v = np.concatenate([np.ravel(np.asarray(a, np.float64)) for a in values]) if len(values) else np.array([])
    return v[np.isfinite(v)]


def y_limits(values: Sequence[np.ndarray], always: Sequence[float] = (), pad: float = 0.08
             ) -> tuple[float, float] | None:
    """``(low, high)`` holding every finite value of ``values`` and of ``always`` (reference
    lines), padded by ``pad`` of the range; ``None`` when nothing is finite. Nothing is
    ever left outside: a figure never clips data away (outliers go on a symlog axis,
    :func:`outlier_linthresh`)."""
    v = np.concatenate([_finite(values), [float(a) for a in always if np.isfinite(a)]])
    if v.size == 0:
        return None
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, 1e-6 * max(1.0, abs(hi)), 1e-9)
    return lo - pad * span, hi + pad * span


def outlier_linthresh(values: Sequence[np.ndarray], always: Sequence[float] = ()) -> float | None:
    """The linear range of a symlog y axis when some finite value lies beyond 3 interquartile
    ranges of the quartiles (a -1e6 chunk among returns of -40): the largest absolute value
    of the rest, so the bulk stays linear and readable and the outliers stay drawn, on a
    logarithmic stretch. ``None`` when there is no outlier (a plain linear axis)."""
    v = _finite(values)
    if v.size < 4:
        return None
    q1, q3 = np.percentile(v, [25, 75])
    iqr = q3 - q1
    inside = (v >= q1 - 3 * iqr) & (v <= q3 + 3 * iqr)
    if inside.all() or not inside.any():
        return None
    bulk = np.concatenate([v[inside], [float(a) for a in always if np.isfinite(a)]])
    return float(max(np.abs(bulk).max(), 1e-6))


def seeds_text(n: int) -> str:
    """``"1 seed"``, ``"2 seeds"``."""
    return f"{n} seed" if n == 1 else f"{n} seeds"


def _colours(panels: Sequence[Panel]) -> dict[str, str]:
    """One colour per curve label, in order of first appearance (same label, same colour)."""
    from swarm_bench.figures.style import PALETTE

    out: dict[str, str] = {}
    for p in panels:
        for c in p.curves:
            out.setdefault(c.label, PALETTE[len(out) % len(PALETTE)])
    return out


def draw_panel(ax, panel: Panel, colours: Mapping[str, str], estimator: str = "iqm",
               n_boot: int = CURVE_BOOT) -> dict[str, Any]:
    """Draw ``panel`` on ``ax``: each curve's estimate (line and markers) and interval
    (band), the reference lines, y-limits holding all of them; returns ``{"curves": n
    drawn, "values": [...]}`` (the values, references included, the y-limits hold)."""
    drawn, values = 0, []
    for c in panel.curves:
        band = curve_band(c.per_seed, estimator, n_boot=n_boot)
        x = c.steps[band["keep"]]
        if x.size == 0:
            continue
        colour = colours[c.label]
        # Markers keep a curve of one or two evaluations visible (a line needs two points).
        note = ", no interval" if c.n_seeds == 1 else ""
        ax.plot(x, band["mid"], color=colour, marker="o", ms=2.8 if x.size > 1 else 4.5,
                gid=f"curve:{c.label}", label=f"{c.label} ({seeds_text(c.n_seeds)}{note})")
        if c.n_seeds > 1:
            ax.fill_between(x, band["lo"], band["hi"], color=colour, alpha=0.2, linewidth=0,
                            gid=f"band:{c.label}")
        drawn += 1
        values += [band["mid"], band["lo"], band["hi"]]
    for name, value in sorted(panel.references.items()):
        ax.axhline(value, **REFERENCE_STYLE.get(name, {"color": "0.4", "ls": "--", "lw": 1.0}),
                   label=f"{name} policy", gid=f"reference:{name}", zorder=1)
    if not drawn:
        ax.text(0.5, 0.5, "no data yet", transform=ax.transAxes, ha="center", va="center", color="0.4")
    refs = list(panel.references.values())
    linthresh = outlier_linthresh(values, refs)
    if linthresh is not None:  # outliers: drawn on a symlog stretch, never cut off
        ax.set_yscale("symlog", linthresh=linthresh, linscale=4.0)
        ax.text(0.99, 0.01, "symlog axis (outliers)", transform=ax.transAxes, ha="right", va="bottom",
                fontsize="x-small", color="0.4")
    lim = y_limits(values, refs)
    if lim is not None:
        ax.set_ylim(*lim)
    ax.set_title(panel.title)
    human_steps_axis(ax.xaxis)
    ax.set_xlim(left=0)
    return {"curves": drawn, "values": values + [np.asarray(refs, np.float64)]}


def share_y(axes: Sequence[Any], values: Sequence[np.ndarray]) -> None:
    """One y-scale for ``axes``: limits holding every value of every panel (a symlog axis
    on all of them when some value is an outlier), so panels compare at a glance."""
    linthresh = outlier_linthresh(values)
    lim = y_limits(values)
    for ax in axes:
        ax.set_yscale("symlog", linthresh=linthresh, linscale=4.0) if linthresh else ax.set_yscale("linear")
        if lim is not None:
            ax.set_ylim(*lim)


def sample_efficiency_figure(panels: Sequence[Panel], *, title: str | None = None, estimator: str = "iqm",
                             ncols: int | None = None, ylabel: str = "team return",
                             xlabel: str = "env steps per seed", panel_size: tuple[float, float] = (3.2, 2.4),
                             n_boot: int = CURVE_BOOT, sharey: bool = False):
    """A :class:`~matplotlib.figure.Figure` of ``panels`` in a grid of ``ncols`` columns.

    Every panel: its curves (``estimator`` over seeds with the 95% interval) and reference
    lines; the y label states the estimator; one legend for the whole figure, below the
    panels. ``panel_size`` is one panel's (width, height) in inches. ``sharey``: one
    y-scale for all panels (:func:`share_y`; panels of one task's settings), else each
    panel's own limits (panels of different tasks). The figure's axes are ``fig.axes``
    in reading order (unused grid cells are removed).
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}")
    if not panels:
        raise ValueError("sample_efficiency_figure needs at least one panel")
    n = len(panels)
    ncols = max(1, min(ncols or n, n))
    nrows = -(-n // ncols)
    colours = _colours(panels)
    with paper_style():
        fig = new_figure(panel_size[0] * ncols + 0.6, panel_size[1] * nrows + 0.9)
        fig.set_layout_engine("constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for ax in axes[n:]:
            ax.remove()
        drawn = [draw_panel(ax, panel, colours, estimator, n_boot)
                 for ax, panel in zip(axes, panels, strict=False)]
        if sharey and n > 1:
            share_y(axes[:n], [v for d in drawn for v in d["values"]])
        for k, ax in enumerate(axes[:n]):
            if k // ncols == nrows - 1 or k + ncols >= n:
                ax.set_xlabel(xlabel)
            if k % ncols == 0:
                ax.set_ylabel(f"{ylabel}\n({ESTIMATORS[estimator]} over seeds, 95% CI)")
        handles: dict[str, Any] = {}
        for ax in axes[:n]:
            for h, la in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(la, h)
        # One legend per figure: the curves first, then the reference lines.
        labels = sorted(handles, key=lambda la: (la.endswith(" policy"), list(handles).index(la)))
        if labels:
            fig.legend([handles[la] for la in labels], labels, loc="outside lower center",
                       ncol=min(len(labels), 4))
        if title:
            fig.suptitle(title)
    return fig

