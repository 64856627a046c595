"""``swarm-bench experiment report DIR``: tables, figures and claim verdicts of an experiment.

Scores (team return: undiscounted, summed over agents, of the deterministic policy on the
fixed evaluation keys) per seed of each cell:

- ``final``: the mean over evaluation episodes at the run's last evaluation;
- ``auc``: the mean of that over all evaluations of the run (a learning-speed score: two
  runs with equal final returns differ when one got there sooner);
- ``train_max``: the paper's metric, the best mean team return over 500 consecutive
  *training* episodes (stochastic policy, ``train_episodes.jsonl``; all of them when a
  seed has fewer). Undiscounted, summed over agents; the paper's own wording suggests it
  may have discounted, so compare magnitudes with care.

Across seeds, a cell reports the **IQM** of its seeds' scores with a **95%
stratified-bootstrap interval** (:func:`swarm_bench.stats.aggregate_iqm_ci`, one task
column), and each claim "X beats Y" the **probability of improvement** P(X > Y) with its
95% interval (:func:`swarm_bench.stats.average_probability_of_improvement_ci`). A claim
*holds* where the interval lies above 0.5, is *reversed* where it lies below 0.5, and is
*not settled* otherwise. Writes ``DIR/report/report.md``, ``DIR/report/summary.json`` and
one learning-curve figure per (experiment, task, rule set) under ``DIR/report/figures/``.
Cells not finished yet are reported as missing, never guessed.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.core.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from swarm_bench.experiments.runner import run_dir_of, status
from swarm_bench.experiments.spec import Cell, Claim, Plan, plan_from_json

#: The paper's metric: the best mean over this many consecutive training episodes.
PAPER_WINDOW = 500
#: Score name -> what the tables call it.
SCORES = {"final": "final policy (evaluation)", "train_max": "the paper's metric: best mean over 500 "
          "consecutive training episodes", "auc": "mean over all evaluations"}
#: Bootstrap replicates of the table intervals and the claims (curves use fewer).
N_BOOT = 10_000
_CURVE_BOOT = 1000


def read_plan(out: str | Path) -> Plan:
    """The plan of an experiment directory (``ValueError`` when there is none)."""
    path = Path(out) / "plan.json"
    if not path.is_file():
        raise ValueError(f"{out} has no plan.json; give the --out DIR of 'swarm-bench experiment run'")
    try:
        return plan_from_json(json.loads(path.read_text()))
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{path} is not a readable plan ({exc}); rerun 'swarm-bench experiment run'"
                         ) from None


def eval_curves(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(steps [K], per_seed_mean [n_seeds, K])`` team returns from ``eval_history.jsonl``.

    Seeds in ``config.json`` order; a step missing for some seed is dropped.
    """
    cfg = json.loads((run_dir / "config.json").read_text())
    seeds = [int(s) for s in cfg["seeds"]]
    by_step: dict[int, dict[int, float]] = {}
    for line in (run_dir / "eval_history.jsonl").read_text().splitlines():
        if line.strip():
            row = json.loads(line)
            by_step.setdefault(int(row["step"]), {})[int(row["seed"])] = float(
                np.mean(row["metrics"]["team_return"]))
    steps = [s for s in sorted(by_step) if all(k in by_step[s] for k in seeds)]
    vals = np.array([[by_step[s][k] for s in steps] for k in seeds], np.float64)
    vals = vals.reshape(len(seeds), len(steps))
    return np.array(steps, np.int64), vals


def train_max(run_dir: Path, window: int = PAPER_WINDOW) -> np.ndarray:
    """``[n_seeds]`` best mean team return over ``window`` consecutive training episodes.

    Reads ``train_episodes.jsonl`` (episodes in training order); a seed with fewer than
    ``window`` episodes scores the mean of all of them. ``ValueError`` when a seed has none.
    """
    cfg = json.loads((run_dir / "config.json").read_text())
    per_seed: list[list[float]] = [[] for _ in cfg["seeds"]]
    path = run_dir / "train_episodes.jsonl"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no train_episodes.jsonl (trained before episodes were logged)")
    for line in path.read_text().splitlines():
        if line.strip():
            for acc, rets in zip(per_seed, json.loads(line)["team_return"], strict=True):
                acc.extend(rets)
    out = []
    for i, rets in enumerate(per_seed):
        if not rets:
            raise ValueError(f"{run_dir}: seed {cfg['seeds'][i]} finished no training episode")
        w = min(window, len(rets))
        c = np.concatenate([[0.0], np.cumsum(np.asarray(rets, np.float64))])
        out.append(float(np.max((c[w:] - c[:-w]) / w)))
    return np.array(out)


def seed_scores(run_dir: Path, metric: str) -> np.ndarray:
    """``[n_seeds]`` scores of one finished run (module docstring)."""
    if metric == "train_max":
        return train_max(run_dir)
    _, vals = eval_curves(run_dir)
    if vals.shape[1] == 0:
        raise ValueError(f"{run_dir} has no evaluation; was it trained with eval_episodes > 0?")
    return vals[:, -1] if metric == "final" else vals.mean(axis=1)


def _iqm_ci(scores: np.ndarray, n_boot: int) -> dict[str, Any]:
    from swarm_bench.stats import aggregate_iqm_ci

    r = aggregate_iqm_ci(scores[:, None], n_boot=n_boot, seed=0)
    return {"iqm": r["iqm"], "ci": r["ci"], "n_seeds": int(scores.size)}


def _fmt(s: dict[str, Any] | None) -> str:
    if s is None:
        return "—"
    return f"{s['iqm']:.1f} [{s['ci'][0]:.1f}, {s['ci'][1]:.1f}]"


def _matches(cell: Cell, sel: tuple[tuple[str, str], ...]) -> bool:
    labels = cell.labels()
    return all(labels[k] == v for k, v in sel)


def claim_rows(plan: Plan, claim: Claim, scores: dict[tuple[str, str], np.ndarray]) -> list[dict[str, Any]]:
    """One row per matched (X cell, Y cell) pair of ``claim``: P(X > Y), its interval, verdict.

    Pairs agree on every label the claim does not select on (experiment, task, rules, and
    variant or algorithm); pairs lacking scores (a run not finished, or no training
    episode for ``train_max``) are listed with ``p`` None and verdict ``"no data"``.
    """
    from swarm_bench.stats import average_probability_of_improvement_ci

    keys = {k for k, _ in claim.x}
    rest = lambda c: tuple((k, v) for k, v in c.labels().items() if k not in keys)  # noqa: E731
    cells = [c for c in plan.cells if c.experiment in claim.experiments]
    ys = {rest(c): c for c in cells if _matches(c, claim.y)}
    rows = []
    for cx in cells:
        if not _matches(cx, claim.x) or rest(cx) not in ys:
            continue
        cy = ys[rest(cx)]
        row = dict(rest(cx), x=cx.run_id, y=cy.run_id, p=None, ci=None, verdict="no data")
        sx, sy = scores.get((cx.run_id, claim.metric)), scores.get((cy.run_id, claim.metric))
        if sx is not None and sy is not None:
            r = average_probability_of_improvement_ci(sx[:, None], sy[:, None], n_boot=N_BOOT, seed=0)
            verdict = "holds" if r["ci"][0] > 0.5 else "reversed" if r["ci"][1] < 0.5 else "not settled"
            row.update(p=r["p"], ci=r["ci"], verdict=verdict)
        rows.append(row)
    return rows


def curve_figure(series: dict[str, list[tuple[str, np.ndarray, np.ndarray]]], title: str):
    """A :class:`matplotlib.figure.Figure`: one panel per variant, one line per algorithm.

    ``series[variant] = [(algo, steps [K], per_seed [n_seeds, K]), ...]``; each line is the
    IQM over seeds at every evaluation with its 95% stratified-bootstrap band.
    """
    from matplotlib.figure import Figure

    n = max(1, len(series))
    width = 3.6 * n + 1.2  # inches: 1.2 for the axis labels and margins
    fig = Figure(figsize=(width, 4.0), dpi=100)
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True, squeeze=False)[0])
    for ax, (variant, lines) in zip(axes, series.items(), strict=False):
        for j, (algo, steps, vals) in enumerate(lines):
            if vals.shape[1] == 0:
                continue
            stats = [_iqm_ci(vals[:, k], _CURVE_BOOT) for k in range(vals.shape[1])]
            mid = [s["iqm"] for s in stats]
            ax.plot(steps, mid, color=f"C{j}", label=f"{algo} ({vals.shape[0]} seeds)")
            ax.fill_between(steps, [s["ci"][0] for s in stats], [s["ci"][1] for s in stats],
                            color=f"C{j}", alpha=0.2)
        ax.set_title(variant, fontsize=10)
        ax.set_xlabel("env steps per seed")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("team return (IQM, 95% CI)")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=min(3, len(handles)), frameon=False, fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.9 / width, right=1 - 0.15 / width, top=0.85, bottom=0.3, wspace=0.08)
    return fig


def _write_png(fig, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())


def timing_section(out: Path, done: set[str], summary: dict[str, Any]) -> list[str]:
    """Markdown lines: where the finished runs' time went, and each session's wall time.

    Sums the runs' ``timing.jsonl`` (one line per training session; compilation is
    estimated as the first chunk's surplus over the median later chunk). Workers run in
    parallel, so the sums exceed the sessions' wall time.
    """
    from swarm_bench.baselines.driver import TIMING_FILE
    from swarm_bench.experiments.runner import SESSIONS_NAME

    keys = ("wall_s", "compile_s", "train_s", "eval_s", "checkpoint_s")
    total = dict.fromkeys(keys, 0.0)
    timed = 0
    for rid in sorted(done):
        path = run_dir_of(out, rid) / TIMING_FILE
        if not path.is_file():
            continue
        timed += 1
        for line in path.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                for k in keys:
                    total[k] += row.get(k) or 0.0
    sessions = []
    if (out / SESSIONS_NAME).is_file():
        sessions = [json.loads(x) for x in (out / SESSIONS_NAME).read_text().splitlines() if x.strip()]
    summary["timing"] = {"runs_timed": timed, **{k: round(v, 1) for k, v in total.items()},
                         "sessions": sessions}
    if not timed:
        return []
    md = ["## Where the time went", "",
          f"Summed over the {timed} finished runs that logged it (`timing.jsonl`; compilation is the "
          "first chunk's surplus over the median later chunk; worker processes overlap, so sums "
          "exceed wall time):", "",
          "| run wall | compile (training step) | training | evaluation (incl. its compile) | checkpoints |",
          "|---|---|---|---|---|",
          "| " + " | ".join(f"{total[k]:.0f} s" for k in keys) + " |", ""]
    parents = [s for s in sessions if s.get("process") in ("parent", "single")]
    if parents:
        md += ["Sessions of `experiment run` (wall time): " + ", ".join(
            f"{s['wall_s']:.0f} s ({s.get('workers', 1)} process{'es' if s.get('workers', 1) > 1 else ''})"
            for s in parents), ""]
    return md


def write_report(out: str | Path, figures: bool = True) -> Path:
    """Write ``out/report/report.md`` (+ ``summary.json``, figures); returns the Markdown path."""
    out = Path(out)
    plan = read_plan(out)
    rdir = out / "report"
    (rdir / "figures").mkdir(parents=True, exist_ok=True)
    done = {rid for rid in plan.runs() if status(out, rid) == "done"}
    scores: dict[tuple[str, str], np.ndarray] = {}
    for rid in done:
        for metric in SCORES:
            try:
                scores[(rid, metric)] = seed_scores(run_dir_of(out, rid), metric)
            except ValueError:
                if metric != "train_max":  # runs older than episode logging lack only this one
                    raise
    cell_stats = {key: _iqm_ci(v, N_BOOT) for key, v in scores.items()}

    md = [f"# {plan.title}", "",
          f"Experiment file `{plan.source}`; {len(done)} of {len(plan.runs())} runs finished "
          f"({len(plan.cells)} cells; identical cells share a run). Team return (undiscounted, summed "
          "over agents) of the final policy (deterministic, fixed evaluation keys) and the paper's metric "
          "(best mean over 500 consecutive training episodes): IQM over seeds [95% stratified-bootstrap "
          "interval]. `—`: run not finished (paper's metric: or no training episode ended yet).", ""]
    summary: dict[str, Any] = {"title": plan.title, "runs_done": len(done), "runs": len(plan.runs()),
                               "tables": [], "claims": []}
    for exp in plan.experiments:
        md += [f"## {exp.title}" + (f" ({exp.paper})" if exp.paper else ""), ""]
        for task in sorted({c.task for c in plan.cells if c.experiment == exp.name}):
            for rules in exp.rules:
                cells = {(c.variant, c.algo): c for c in plan.cells
                         if c.experiment == exp.name and c.task == task and c.rules == rules}
                md += [f"### {task}, rules `{rules}`", ""]
                table = {"experiment": exp.name, "task": task, "rules": rules,
                         "rows": [dict({m: cell_stats.get((cells[(v, a)].run_id, m)) for m in SCORES},
                                       variant=v, algo=a, run_id=cells[(v, a)].run_id)
                                  for v in exp.variants for a in exp.algorithms]}
                for metric in ("final", "train_max"):
                    md += [f"{SCORES[metric]}:", "", "| variant | " + " | ".join(exp.algorithms) + " |",
                           "|---|" + "---|" * len(exp.algorithms)]
                    for v in exp.variants:
                        row = [_fmt(cell_stats.get((cells[(v, a)].run_id, metric))) for a in exp.algorithms]
                        md.append(f"| {v} | " + " | ".join(row) + " |")
                    md.append("")
                if exp.paper_scores and rules == "paper-code":
                    paper = {(v, a): exp.paper_score(task, a, v)
                             for v in exp.variants for a in exp.algorithms}
                    if any(x is not None for x in paper.values()):
                        md += ["the paper's numbers (one run per cell, its metric, its code's rules):", "",
                               "| variant | " + " | ".join(exp.algorithms) + " |",
                               "|---|" + "---|" * len(exp.algorithms)]
                        for v in exp.variants:
                            row = ["—" if paper[(v, a)] is None else f"{paper[(v, a)]:.1f}"
                                   for a in exp.algorithms]
                            md.append(f"| {v} | " + " | ".join(row) + " |")
                        md.append("")
                        for row in table["rows"]:
                            row["paper"] = paper[(row["variant"], row["algo"])]
                series: dict[str, list] = {}
                for v in exp.variants:
                    for a in exp.algorithms:
                        rid = cells[(v, a)].run_id
                        if rid in done:
                            series.setdefault(v, []).append((a, *eval_curves(run_dir_of(out, rid))))
                if figures and series:
                    name = f"{exp.name}-{task}-{rules}.png"
                    fig = curve_figure(series, f"{exp.title}: {task}, rules {rules}")
                    _write_png(fig, rdir / "figures" / name)
                    md += [f"![{exp.title}, {task}, {rules}](figures/{name})", ""]
                summary["tables"].append(table)
    if plan.claims:
        md += ["## Claims", "",
               "P(X > Y): probability that a run of X scores above a run of Y [95% stratified-bootstrap "
               "interval]; *holds* when the interval lies above 0.5, *reversed* below, else "
               "*not settled*.", "",
               "| claim | metric | where | P(X > Y) | verdict |", "|---|---|---|---|---|"]
        for claim in plan.claims:
            rows = claim_rows(plan, claim, scores)
            summary["claims"].append({"text": claim.text, "metric": claim.metric, "rows": rows})
            for r in rows:
                where = ", ".join(str(r[k]) for k in ("experiment", "task", "rules", "variant", "algo")
                                  if k in r)
                p = "—" if r["p"] is None else f"{r['p']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}]"
                md.append(f"| {claim.text} | {claim.metric} | {where} | {p} | {r['verdict']} |")
        md.append("")
    md += timing_section(out, done, summary)
    atomic_write_json(rdir / "summary.json", summary)
    path = rdir / "report.md"
    atomic_write_text(path, "\n".join(md))
    return path
