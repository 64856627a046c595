"""``learning_curve.png``: the figure of a run a researcher would show.

Two panels sharing the y axis (team return, summed over agents):

- **evaluation**: the deterministic evaluation return at each evaluation step, the mean
  over seeds of each seed's mean over its episodes, with the 95% two-level bootstrap
  interval over seeds and episodes (:func:`swarm_bench.stats.bootstrap_ci`), and the
  random and greedy scripted policies' returns on the same evaluation keys as
  horizontal reference lines;
- **training**: the mean training episode return over seeds with its min-max band.

The legend sits below the panels (outside the data); y-limits hold everything drawn
except outliers (:func:`robust_ylim`), so one diverged chunk does not squash the curves. The
figure is a :class:`matplotlib.figure.Figure` drawn with the Agg canvas directly: no
pyplot state, and the user's matplotlib backend is never changed.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.core.io import atomic_write_bytes, atomic_write_json

#: Evaluation episodes per scripted reference policy (capped by the run's eval episodes).
REFERENCE_EPISODES = 100
REFERENCE_FILE = "reference_returns.json"
_REF_STYLE = {"random": dict(color="0.45", ls="--"), "greedy": dict(color="0.1", ls=":")}


def reference_returns(run_dir: Path, run_cfg: dict[str, Any], env) -> dict[str, float]:
    """Mean team return of the random and greedy policies on the run's evaluation keys.

    Computed once per run (first call) and kept in ``run_dir/reference_returns.json``,
    keyed by the task config hash, evaluation seed and episode count, so a resumed run
    reuses it. Empty when the run evaluates nothing (``eval_episodes == 0``).
    """
    from swarm_bench import evaluation
    from swarm_bench.policies import POLICIES, make_policy

    episodes = min(int(run_cfg.get("eval_episodes", 0)), REFERENCE_EPISODES)
    if episodes < 1:
        return {}
    ident = {"task_config_hash": run_cfg["task_config_hash"], "eval_seed": int(run_cfg["eval_seed"]),
             "episodes": episodes}
    path = Path(run_dir) / REFERENCE_FILE
    try:
        cached = json.loads(path.read_text())
        if cached.get("ident") == ident:
            return {k: float(v) for k, v in cached["team_return"].items()}
    except (OSError, ValueError, KeyError, AttributeError):
        pass  # absent or unreadable: recompute
    keys = evaluation.eval_keys(ident["eval_seed"], episodes)
    out = {}
    for name in sorted(POLICIES):
        res = evaluation.make_evaluator(env, make_policy(name, env))(None, keys)
        out[name] = float(np.mean(res["team_return"]))
    atomic_write_json(path, {"ident": ident, "team_return": out})
    return out


def _eval_series(history: list[dict[str, Any]]):
    """``(steps [K], mean [K], lo [K], hi [K], n_seeds)`` of the evaluation history."""
    from swarm_bench.stats import bootstrap_ci

    by_step: dict[int, dict[int, np.ndarray]] = {}
    for row in history:
        ret = np.asarray(row["metrics"]["team_return"], np.float64)
        by_step.setdefault(int(row["step"]), {})[int(row["seed"])] = ret
    steps = np.array(sorted(by_step), np.float64)
    mean, lo, hi = [], [], []
    for s in sorted(by_step):
        per_seed = [by_step[s][k] for k in sorted(by_step[s])]
        mean.append(float(np.mean([v.mean() for v in per_seed])))
        a, b = bootstrap_ci(per_seed, "mean", n_boot=1000, seed=0)
        lo.append(a)
        hi.append(b)
    n_seeds = max((len(v) for v in by_step.values()), default=0)
    return steps, np.array(mean), np.array(lo), np.array(hi), n_seeds


def _train_series(rows: list[dict[str, Any]]):
    """``(steps [C], mean [C], lo [C], hi [C], n_seeds)`` of the per-chunk training returns."""
    x = np.array([r["env_steps"] for r in rows], np.float64)
    y = np.array([[np.nan if v is None else v for v in r["team_return"]] for r in rows], np.float64)
    if y.size == 0:
        return x, y, y, y, 0
    with warnings.catch_warnings():  # chunks where no episode ended are all-NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return x, np.nanmean(y, 1), np.nanmin(y, 1), np.nanmax(y, 1), y.shape[1]


def robust_ylim(values: list[np.ndarray], always: list[float] = (), pad: float = 0.08
                ) -> tuple[float, float] | None:
    """``(low, high)`` holding the finite ``values`` except outliers (beyond 3 interquartile
    ranges from the quartiles), widened to hold every value of ``always`` (reference
    lines), padded by ``pad`` of the range (``None`` when nothing is finite)."""
    v = np.concatenate([np.ravel(np.asarray(a, np.float64)) for a in values]) if values else np.array([])
    v = v[np.isfinite(v)]
    keep = [float(a) for a in always if np.isfinite(a)]
    if v.size == 0 and not keep:
        return None
    if v.size:
        q1, q3 = np.percentile(v, [25, 75])
        iqr = q3 - q1
        v = v[(v >= q1 - 3 * iqr) & (v <= q3 + 3 * iqr)]
    lo, hi = min([v.min(initial=np.inf), *keep]), max([v.max(initial=-np.inf), *keep])
    span = max(hi - lo, 1e-6 * max(1.0, abs(hi)), 1e-9)
    return float(lo - pad * span), float(hi + pad * span)


def learning_curve_figure(rows: list[dict[str, Any]], history: list[dict[str, Any]],
                          references: dict[str, float], title: str):
    """The learning-curve :class:`~matplotlib.figure.Figure` (module docstring).

    ``rows``: metrics.jsonl rows (``env_steps``, per-seed ``team_return``); ``history``:
    eval_history.jsonl rows (``step``, ``seed``, ``metrics.team_return`` per episode);
    ``references``: ``{policy name: mean team return}``.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4.2), dpi=100)
    ax_e, ax_t = fig.subplots(1, 2, sharey=True)
    drawn = []
    es, em, elo, ehi, ne = _eval_series(history)
    if len(es):
        ax_e.plot(es, em, marker="o", ms=3, color="C0", label=f"evaluation, mean over {ne} seed(s)")
        ax_e.fill_between(es, elo, ehi, color="C0", alpha=0.25,
                          label="95% bootstrap interval (seeds, episodes)")
        drawn += [em, elo, ehi]
    else:
        ax_e.text(0.5, 0.5, "no evaluation yet", transform=ax_e.transAxes, ha="center", va="center")
    ts, tm, tlo, thi, nt = _train_series(rows)
    if nt:
        ax_t.plot(ts, tm, color="C1", label=f"training, mean over {nt} seed(s)")
        ax_t.fill_between(ts, tlo, thi, color="C1", alpha=0.25, label="training min-max over seeds")
        drawn += [tm]  # the band's extremes are the outliers robust limits should ignore
    for name, value in sorted(references.items()):
        for ax in (ax_e, ax_t):
            ax.axhline(value, lw=1.2, **_REF_STYLE.get(name, {}),
                       label=f"{name} policy" if ax is ax_e else None)
    lim = robust_ylim(drawn, list(references.values()))
    if lim is not None:
        ax_e.set_ylim(*lim)
    ax_e.set_title("evaluation (deterministic policy)")
    ax_t.set_title("training episodes")
    ax_e.set_ylabel("team return (sum over agents)")
    for ax in (ax_e, ax_t):
        ax.set_xlabel("env steps per seed")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    handles, labels = [], []
    for ax in (ax_e, ax_t):
        h, la = ax.get_legend_handles_labels()
        handles += h
        labels += la
    fig.legend(handles, labels, loc="lower center", ncol=3, frameon=False, fontsize=8)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.86, bottom=0.27, wspace=0.06)
    return fig


def write_learning_curve(run_dir: Path, rows: list[dict[str, Any]], history: list[dict[str, Any]],
                         references: dict[str, float], title: str) -> Path:
    """Draw :func:`learning_curve_figure` and write it atomically to ``run_dir/learning_curve.png``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = learning_curve_figure(rows, history, references, title)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    path = Path(run_dir) / "learning_curve.png"
    atomic_write_bytes(path, buf.getvalue())
    return path
