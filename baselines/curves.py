"""``learning_curve.png`` of a run, and runs compared (``swarm-bench curves``).

Both are :func:`swarm_bench.figures.curves.sample_efficiency_figure` (the function the
experiment report draws with too). A run's figure has two panels (team return, summed
over agents):

- **evaluation**: the deterministic policy's return at each evaluation, each seed's mean
  over its evaluation episodes, summarised over seeds by the IQM (the mean below 4
  seeds) with its 95% bootstrap interval over seeds;
- **training**: each seed's mean training episode return per chunk, summarised the same
  way;

with the random and greedy scripted policies' returns on the same evaluation keys as
horizontal reference lines (evaluated once per run, :func:`reference_returns`). One
legend below the panels, human tick labels (50k, 1M), y-limits that hold every value and
the references (:func:`~swarm_bench.figures.curves.y_limits`; outliers on a symlog axis).
Matplotlib is used through the Agg canvas only: no pyplot state, the user's backend
never changes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.core.io import atomic_write_json
from swarm_bench.figures.curves import Curve, Panel, sample_efficiency_figure, y_limits  # noqa: F401
from swarm_bench.figures.style import save_figure

#: Evaluation episodes per scripted reference policy (capped by the run's eval episodes).
REFERENCE_EPISODES = 100
REFERENCE_FILE = "reference_returns.json"
#: Bumped whenever a scripted reference policy changes what it does, so that a cached
#: ``reference_returns.json`` of an older policy is recomputed, never silently reused:
#: 2 = the grid tasks' greedy intercepts (catmouse) and gathers (lumberjacks), issue 31.
REFERENCE_VERSION = 2


def reference_returns(run_dir: Path, run_cfg: dict[str, Any], env) -> dict[str, float]:
    """Mean team return of the random and greedy policies on the run's evaluation keys.

    Computed once per run (first call) and kept in ``run_dir/reference_returns.json``,
    keyed by the task config hash, evaluation seed, episode count and
    :data:`REFERENCE_VERSION`, so a resumed run reuses it and a changed reference policy
    recomputes it. Empty when the run evaluates nothing (``eval_episodes == 0``).
    """
    from swarm_bench import evaluation
    from swarm_bench.policies import POLICIES, make_policy

    episodes = min(int(run_cfg.get("eval_episodes", 0)), REFERENCE_EPISODES)
    if episodes < 1:
        return {}
    ident = {"task_config_hash": run_cfg["task_config_hash"], "eval_seed": int(run_cfg["eval_seed"]),
             "episodes": episodes, "reference_version": REFERENCE_VERSION}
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


def eval_curve(history: list[dict[str, Any]], label: str, seeds: list[int] | None = None) -> Curve:
    """The evaluation :class:`~swarm_bench.figures.curves.Curve` of eval_history.jsonl rows.

    Each seed's value at a step is its mean team return over that evaluation's episodes;
    ``seeds`` (default: every seed in ``history``, sorted) fixes the rows, and a step
    some seed lacks is NaN there (the curve leaves it out).
    """
    by_step: dict[int, dict[int, float]] = {}
    for row in history:
        by_step.setdefault(int(row["step"]), {})[int(row["seed"])] = float(
            np.mean(np.asarray(row["metrics"]["team_return"], np.float64)))
    seeds = sorted({s for v in by_step.values() for s in v}) if seeds is None else [int(s) for s in seeds]
    steps = sorted(by_step)
    vals = np.array([[by_step[t].get(s, np.nan) for t in steps] for s in seeds], np.float64)
    return Curve(label, np.array(steps, np.float64), vals.reshape(len(seeds), len(steps)))


def train_curve(rows: list[dict[str, Any]], label: str) -> Curve:
    """The training :class:`~swarm_bench.figures.curves.Curve` of metrics.jsonl rows: each
    seed's mean training episode return per chunk (NaN where no episode ended)."""
    x = np.array([r["env_steps"] for r in rows], np.float64)
    y = np.array([[np.nan if v is None else v for v in r["team_return"]] for r in rows], np.float64)
    n_seeds = y.shape[1] if y.ndim == 2 else 0
    return Curve(label, x, y.T.reshape(n_seeds, len(rows)))


def learning_curve_figure(rows: list[dict[str, Any]], history: list[dict[str, Any]],
                          references: dict[str, float], title: str, estimator: str = "iqm"):
    """The learning-curve :class:`~matplotlib.figure.Figure` (module docstring).

    ``rows``: metrics.jsonl rows (``env_steps``, per-seed ``team_return``); ``history``:
    eval_history.jsonl rows (``step``, ``seed``, ``metrics.team_return`` per episode);
    ``references``: ``{policy name: mean team return}``. Two panels of
    :func:`~swarm_bench.figures.curves.sample_efficiency_figure`: evaluation, training.
    """
    panels = [Panel("evaluation (deterministic policy)", [eval_curve(history, "evaluation")], references),
              Panel("training episodes (stochastic policy)", [train_curve(rows, "training")], references)]
    return sample_efficiency_figure(panels, title=title, estimator=estimator,
                                    ylabel="team return (sum over agents)", panel_size=(3.6, 2.6))


def write_learning_curve(run_dir: Path, rows: list[dict[str, Any]], history: list[dict[str, Any]],
                         references: dict[str, float], title: str) -> Path:
    """Draw :func:`learning_curve_figure` and write it atomically to ``run_dir/learning_curve.png``."""
    path = Path(run_dir) / "learning_curve.png"
    save_figure(learning_curve_figure(rows, history, references, title), path)
    return path


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def run_curve(run_dir: str | Path, label: str | None = None) -> tuple[Curve, dict[str, Any]]:
    """``(evaluation curve, info)`` of a run directory of ``swarm-bench train``.

    ``info``: ``task_id``, ``algo``, ``task_config_hash``, ``references`` (the cached
    random/greedy returns, ``{}`` when absent). The label defaults to ``"<algo>
    (<run dir name>)"``. ``ValueError`` names a directory that is not a run or has not
    evaluated yet.
    """
    d = Path(run_dir)
    try:
        cfg = json.loads((d / "config.json").read_text())
    except (OSError, ValueError):
        raise ValueError(f"{d} is not a run directory (no readable config.json); give the --out DIR of "
                         "'swarm-bench train'") from None
    history = _read_jsonl(d / "eval_history.jsonl")
    if not history:
        raise ValueError(f"{d} has no evaluation yet (eval_history.jsonl); train it with eval_episodes > 0")
    refs = {}
    try:
        refs = {k: float(v) for k, v in json.loads((d / REFERENCE_FILE).read_text())["team_return"].items()}
    except (OSError, ValueError, KeyError, AttributeError, TypeError):
        pass  # no reference lines then
    label = label or f"{cfg.get('algo', '?')} ({d.resolve().name})"
    info = {"task_id": cfg.get("task_id"), "algo": cfg.get("algo"),
            "task_config_hash": cfg.get("task_config_hash"), "references": refs}
    return eval_curve(history, label, cfg.get("seeds")), info


def comparison_figure(run_dirs: list[str | Path], labels: list[str] | None = None, estimator: str = "iqm",
                      title: str | None = None):
    """One panel per task, one evaluation curve per run (``swarm-bench curves``).

    Runs of different tasks (returns on different scales) get a panel each, with its own
    y-limits holding every curve; runs of one task share a panel. A panel's reference
    lines are drawn when all its runs have the same task configuration (the same greedy
    and random returns hold for all of them). ``labels`` (one per run) replace the
    default ``"<algo> (<dir>)"``; duplicate labels are an error (colours follow labels).
    """
    if not run_dirs:
        raise ValueError("give at least one run directory")
    if labels is not None and len(labels) != len(run_dirs):
        raise ValueError(f"{len(labels)} labels for {len(run_dirs)} run directories; give one label per run")
    got = [run_curve(d, None if labels is None else labels[i]) for i, d in enumerate(run_dirs)]
    names = [c.label for c, _ in got]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"two runs have the label {dup[0]!r}; pass --label NAME once per run to tell "
                         "them apart")
    panels = []
    for task in dict.fromkeys(str(i["task_id"]) for _, i in got):  # in the order given
        runs = [(c, i) for c, i in got if str(i["task_id"]) == task]
        same_config = len({i["task_config_hash"] for _, i in runs}) == 1
        refs = runs[0][1]["references"] if same_config else {}
        note = "" if same_config else " (configurations differ: no reference lines)"
        panels.append(Panel(task + note, [c for c, _ in runs], refs))
    return sample_efficiency_figure(panels, title=title, estimator=estimator, ncols=min(len(panels), 3),
                                    ylabel="evaluation team return", panel_size=(4.6, 3.0))


def write_comparison(run_dirs: list[str | Path], out: str | Path, labels: list[str] | None = None,
                     estimator: str = "iqm", title: str | None = None) -> list[Path]:
    """Draw :func:`comparison_figure` to ``out`` (``.png``, ``.svg`` or ``.pdf``, or a stem
    for all three); returns the paths written."""
    return save_figure(comparison_figure(run_dirs, labels, estimator, title), out)


def reference_line(run_dir: Path, eval_obj: dict[str, Any] | None = None) -> str | None:
    """One line putting a run's final team return beside its scripted references.

    ``"team return -34.3 mean [-35.7, -32.75] (IQM -38.8); scripted means on evaluation key
    set 0 (100 episodes): greedy -29.7, random -40: below greedy"``, from an ``eval.json``
    object (default: the run's own) and the run's cached ``reference_returns.json``. The
    references are mean team returns, so the run is compared by its mean and that mean's
    95% interval (its IQM is shown too: with most episodes ending without a catch the IQM
    sits at the no-catch return and would not compare with a mean); the verdict is "beats
    greedy" or "below greedy" when the interval excludes greedy's mean, else "level with
    greedy". None when either file is missing or they were evaluated from different
    evaluation seeds (then they are not comparable on the same keys).
    """
    run_dir = Path(run_dir)
    try:
        if eval_obj is None:
            eval_obj = json.loads((run_dir / "eval.json").read_text())
        tr = eval_obj["summary"]["team_return"]
        refs = json.loads((run_dir / REFERENCE_FILE).read_text())
        if int(refs["ident"]["eval_seed"]) != int(eval_obj["metadata"]["eval_seed"]):
            return None
        team, eps = refs["team_return"], int(refs["ident"]["episodes"])
        lo, hi = (float(v) for v in tr["ci95"])
        head = f"team return {float(tr['mean']):.4g} mean [{lo:.4g}, {hi:.4g}] (IQM {float(tr['iqm']):.4g})"
        tail = ", ".join(f"{k} {float(team[k]):.4g}" for k in ("greedy", "random") if k in team)
        verdict = ""
        if "greedy" in team:
            g = float(team["greedy"])
            verdict = ": " + ("beats greedy" if lo > g else "below greedy" if hi < g else "level with greedy")
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None
    seed = int(refs["ident"]["eval_seed"])
    return f"{head}; scripted means on evaluation key set {seed} ({eps} episodes): {tail}{verdict}"
