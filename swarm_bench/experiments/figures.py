"""The experiment report's figures: the paper's Figures 4-8 per experiment, and aggregates.

For every experiment of a plan (:func:`experiment_curves_figure`): a grid of panels, one
per setting (task x rule set as rows, variants as columns, like the paper's Figures
4-8), one curve per algorithm: the IQM over seeds of the deterministic evaluation's team
return at each evaluation, with its 95% bootstrap interval, and the greedy and random
scripted policies as reference lines (:func:`swarm_bench.figures.curves.sample_efficiency_figure`).

And the rliable-style aggregates over the experiment's settings
(:func:`aggregate_figure`), computed by the same statistics as the leaderboard
(:mod:`swarm_bench.stats`; the threshold grid of :func:`swarm_bench.leaderboard.scoring.profile_taus`):

- **IQM** of the normalised final scores of every algorithm over all seed x setting
  scores, with its 95% stratified-bootstrap interval;
- **probability of improvement** P(X > Y) for every pair of algorithms, averaged over
  settings, with its interval;
- **performance profiles**: the fraction of seed x setting scores above each threshold,
  with pointwise 95% bands.

A seed's score on a setting is normalised as the leaderboard does
(:func:`swarm_bench.stats.normalise`), between the two scripted policies on the run's
own evaluation keys: 0 is the worse and 1 the better of the random policy and the
greedy chase (on some settings the greedy chase scores below random, so a fixed
"greedy = 1" would flip the scale there). Only settings where every algorithm finished
(and the two references differ) enter, so all algorithms are compared on the same
settings.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarm_bench.figures.curves import Panel, sample_efficiency_figure
from swarm_bench.figures.style import new_figure, paper_style

#: Bootstrap replicates of the aggregate intervals.
AGG_BOOT = 2000
#: Seed of every bootstrap here (fixed: a report is rebuilt bit for bit).
AGG_SEED = 0


def experiment_curves_figure(panels: Sequence[Panel], ncols: int, title: str):
    """The panel grid of one experiment: ``panels`` in reading order, ``ncols`` variants per row,
    one y-scale for all of them (the settings of one experiment compare at a glance)."""
    return sample_efficiency_figure(panels, title=title, ncols=ncols, ylabel="evaluation team return",
                                    panel_size=(3.0, 2.3), sharey=True)


def aggregate_stats(scores: Mapping[str, np.ndarray], n_boot: int = AGG_BOOT, seed: int = AGG_SEED
                    ) -> dict[str, Any]:
    """IQM, pairwise probabilities of improvement and performance profiles of ``scores``.

    ``scores[algo]``: ``[n_seeds, n_settings]`` normalised scores, the same settings (columns)
    for every algorithm. Returns a JSON-ready dict: ``iqm`` ``{algo: {"iqm", "ci"}}``,
    ``poi`` ``[{"x", "y", "p", "ci"}]`` for every pair in ``scores`` order, ``profiles``
    ``{algo: {"taus", "profile", "low", "high"}}``.
    """
    from swarm_bench import stats
    from swarm_bench.leaderboard.scoring import profile_taus

    if not scores:
        raise ValueError("aggregate_stats needs the scores of at least one algorithm")
    if len({np.shape(v)[1] for v in scores.values()}) != 1:
        raise ValueError("every algorithm needs scores on the same settings (columns)")
    iqm = {}
    for a, v in scores.items():
        r = stats.aggregate_iqm_ci(v, n_boot=n_boot, seed=seed)
        iqm[a] = {"iqm": r["iqm"], "ci": r["ci"]}
    poi = []
    for x, y in itertools.combinations(scores, 2):
        r = stats.average_probability_of_improvement_ci(scores[x], scores[y], n_boot=n_boot, seed=seed + 1)
        poi.append({"x": x, "y": y, "p": r["p"], "ci": r["ci"]})
    taus = profile_taus([{"scores": np.asarray(v).tolist()} for v in scores.values()])
    profiles = {}
    for a, v in scores.items():
        r = stats.performance_profile_ci(v, taus, n_boot=n_boot, seed=seed + 2)
        profiles[a] = {k: r[k] for k in ("taus", "profile", "low", "high")}
    return {"iqm": iqm, "poi": poi, "profiles": profiles}


def _padded_range(values: Sequence[float], pad: float = 0.08) -> tuple[float, float]:
    """``(low, high)`` holding every finite value with ``pad`` of the range on each side, so
    no point or interval end sits on the axis edge."""
    v = np.asarray([x for x in values if np.isfinite(x)], np.float64)
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, 1e-6)
    return lo - pad * span, hi + pad * span


def aggregate_figure(agg: Mapping[str, Any], title: str, n_settings: int, n_seeds: Mapping[str, int]):
    """Three panels of :func:`aggregate_stats`'s result ``agg``: IQM, P(X > Y), profiles.

    Colours follow the algorithms' order (the curves' colours in the panel grid).
    """
    from swarm_bench.figures.style import PALETTE

    algos = list(agg["iqm"])
    colour = {a: PALETTE[i % len(PALETTE)] for i, a in enumerate(algos)}
    with paper_style():
        fig = new_figure(10.0, max(2.6, 0.9 + 0.32 * max(len(algos), len(agg["poi"]))))
        fig.set_layout_engine("constrained")
        ax_i, ax_p, ax_f = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1, 1.15, 1.25]})
        ys = np.arange(len(algos))[::-1]
        for y, a in zip(ys, algos, strict=True):
            r = agg["iqm"][a]
            eb = ax_i.errorbar([r["iqm"]], [y], xerr=[[r["iqm"] - r["ci"][0]], [r["ci"][1] - r["iqm"]]],
                               fmt="o", capsize=3, color=colour[a])
            eb.lines[0].set_gid(f"iqm:{a}")  # the marker (the bars and caps are its interval)
        ax_i.set_yticks(ys, [f"{a} ({n_seeds[a]} seed{'s' if n_seeds[a] != 1 else ''})" for a in algos])
        for x, what in ((0.0, "worse scripted"), (1.0, "better scripted")):
            ax_i.axvline(x, color="0.6", ls=(0, (4, 2)), lw=0.9)
            ax_i.text(x, ys.max() + 0.45, what, color="0.4", ha="center", va="bottom", fontsize=7)
        ax_i.set_ylim(-0.6, ys.max() + 0.9)
        # Every point, interval end and the 0 / 1 reference lines inside, none on the axis edge.
        ends = [v for a in algos for v in (*agg["iqm"][a]["ci"], agg["iqm"][a]["iqm"])]
        ax_i.set_xlim(*_padded_range([*ends, 0.0, 1.0]))
        ax_i.set_xlabel("IQM of normalised score (95% CI)")
        ax_i.set_title(f"aggregate IQM ({n_settings} settings)")
        pairs = agg["poi"]
        yp = np.arange(len(pairs))[::-1]
        for y, r in zip(yp, pairs, strict=True):
            eb = ax_p.errorbar([r["p"]], [y], xerr=[[r["p"] - r["ci"][0]], [r["ci"][1] - r["p"]]], fmt="s",
                               ms=4, capsize=3, color=colour[r["x"]])
            eb.lines[0].set_gid(f"poi:{r['x']}>{r['y']}")
        ax_p.axvline(0.5, color="0.6", ls=(0, (4, 2)), lw=0.9)
        if pairs:
            ax_p.set_yticks(yp, [f"P({r['x']} > {r['y']})" for r in pairs])
            ax_p.set_ylim(-0.6, yp.max() + 0.6)
        else:
            ax_p.text(0.5, 0.5, "one algorithm: no pairs", transform=ax_p.transAxes, ha="center", color="0.4")
        ax_p.set_xlim(-0.04, 1.04)  # a probability of 0 or 1 stays off the axis edge
        ax_p.set_xlabel("probability of improvement (95% CI)")
        ax_p.set_title("probability of improvement")
        for a in algos:
            p = agg["profiles"][a]
            (line,) = ax_f.plot(p["taus"], p["profile"], drawstyle="steps-post", color=colour[a], label=a,
                                gid=f"profile:{a}")
            ax_f.fill_between(p["taus"], p["low"], p["high"], step="post", color=colour[a], alpha=0.15,
                              linewidth=0)
        for x in (0.0, 1.0):
            ax_f.axvline(x, color="0.6", ls=(0, (4, 2)), lw=0.9)
        ax_f.set_ylim(-0.02, 1.02)
        ax_f.set_xlabel(r"normalised score $\tau$ (0 / 1 = worse / better scripted policy)")
        ax_f.set_ylabel(r"fraction of runs > $\tau$")
        ax_f.set_title("performance profiles (95% bands)")
        ax_f.legend(loc="upper right")
        fig.suptitle(title)
    return fig
