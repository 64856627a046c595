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
*not settled* otherwise; with fewer than :data:`MIN_VERDICT_SEEDS` seeds on either side it
is *not settled (N seeds)* whatever the interval (a bootstrap over 2 seeds gives
[0.00, 0.00]-wide intervals that say nothing). Writes ``DIR/report/report.md``,
``DIR/report/summary.json`` and,
per experiment, under ``DIR/report/figures/`` as PNG, SVG and PDF
(:mod:`swarm_bench.experiments.figures`): ``<experiment>-curves`` (one panel per setting,
one learning curve per algorithm, like the paper's Figures 4-8) and
``<experiment>-aggregate`` (IQM, probability of improvement and performance profiles of
the normalised final scores over the experiment's settings). Cells not finished yet are
reported as missing, never guessed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.core.io import atomic_write_bytes, atomic_write_json, atomic_write_text, read_jsonl
from swarm_bench.experiments.reduce import PAPER_WINDOW  # the paper's metric's window (re-exported)
from swarm_bench.experiments.runner import run_dir_of, status
from swarm_bench.experiments.spec import Cell, Claim, Plan, plan_from_json

#: Score name -> what the tables call it.
SCORES = {"final": "final policy (evaluation)", "train_max": "the paper's metric: best mean over 500 "
          "consecutive training episodes", "auc": "mean over all evaluations"}
#: Bootstrap replicates of the table intervals and the claims (curves use fewer).
N_BOOT = 10_000
#: Fewest seeds per side for a claim verdict other than "not settled (N seeds)" (rliable's
#: bootstrap over fewer seeds gives intervals too narrow to mean anything).
MIN_VERDICT_SEEDS = 5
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
    for row in read_jsonl(run_dir / "eval_history.jsonl", what="run log"):
        by_step.setdefault(int(row["step"]), {})[int(row["seed"])] = float(
            np.mean(row["metrics"]["team_return"]))
    steps = [s for s in sorted(by_step) if all(k in by_step[s] for k in seeds)]
    vals = np.array([[by_step[s][k] for s in steps] for k in seeds], np.float64)
    vals = vals.reshape(len(seeds), len(steps))
    return np.array(steps, np.int64), vals


def train_max(run_dir: Path, window: int = PAPER_WINDOW) -> np.ndarray:
    """``[n_seeds]`` best mean team return over ``window`` consecutive training episodes.

    Read from the run's ``reductions.json`` (:mod:`.reduce`, written when the run finished:
    a run brought back from a GPU machine without its episode log still has the metric),
    else computed from ``train_episodes.jsonl`` (episodes in training order); a seed with
    fewer than ``window`` episodes scores the mean of all of them. ``ValueError`` when a seed
    has none.
    """
    from swarm_bench.experiments.reduce import best_window_mean, episode_returns, read_train_max

    kept = read_train_max(run_dir, window)
    if kept is not None:
        return kept
    cfg = json.loads((run_dir / "config.json").read_text())
    out = []
    for seed, rets in zip(cfg["seeds"], episode_returns(run_dir), strict=True):
        if not rets.size:
            raise ValueError(f"{run_dir}: seed {seed} finished no training episode")
        out.append(best_window_mean(rets, window))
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
            n_seeds = min(len(sx), len(sy))
            if n_seeds < MIN_VERDICT_SEEDS:
                verdict = f"not settled ({n_seeds} seeds)"
            row.update(p=r["p"], ci=r["ci"], verdict=verdict)
        rows.append(row)
    return rows


def _references(run_dir: Path) -> dict[str, float]:
    """The run's cached random/greedy team returns (``reference_returns.json``), ``{}`` if absent."""
    from swarm_bench.baselines.curves import REFERENCE_FILE

    try:
        refs = json.loads((run_dir / REFERENCE_FILE).read_text())["team_return"]
        return {str(k): float(v) for k, v in refs.items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def refresh_references(out: str | Path, log=print) -> int:
    """Recompute the scripted references of every finished run whose cached
    ``reference_returns.json`` another reference policy wrote (its ident names another
    :data:`swarm_bench.baselines.curves.REFERENCE_VERSION`); returns how many were stale.

    Runs of one task setting share one evaluation (same task config, evaluation seed and
    episode count give the same references, with or without the belief wrapper), so a
    grid of 120 runs evaluates each of its 36 distinct settings once. ``ValueError`` when a
    run's task definition changed since it ran.
    """
    import swarm_bench
    from swarm_bench.baselines.curves import REFERENCE_FILE, REFERENCE_VERSION, reference_returns

    out = Path(out)
    plan = read_plan(out)
    done_by_key: dict[tuple, Path] = {}
    stale: list[tuple[Path, dict[str, Any], tuple]] = []
    for rid in sorted(r for r in plan.runs() if status(out, r) == "done"):
        d = run_dir_of(out, rid)
        cfg = json.loads((d / "config.json").read_text())
        try:
            cached = json.loads((d / REFERENCE_FILE).read_text()).get("ident", {})
        except (OSError, ValueError, AttributeError):
            cached = {}
        # The belief wrapper adds observation features but neither dynamics nor random
        # draws, so a scripted policy scores the same with it and without it.
        key = (cfg["task_config_hash"], int(cfg["eval_seed"]), int(cfg["eval_episodes"]))
        if cached.get("reference_version") == REFERENCE_VERSION:
            done_by_key.setdefault(key, d)
            continue
        stale.append((d, cfg, key))
    for d, cfg, key in stale:
        rid = d.name
        if key in done_by_key:
            atomic_write_bytes(d / REFERENCE_FILE, (done_by_key[key] / REFERENCE_FILE).read_bytes())
            continue
        env = swarm_bench.make(cfg["task_id"], **cfg["task_overrides"])  # no belief: same returns, less work
        if env.config_hash != cfg["task_config_hash"]:
            raise ValueError(f"{d}: task {cfg['task_id']} changed since this run (config hash "
                             f"{env.config_hash}, the run's {cfg['task_config_hash']}); its references "
                             "cannot be recomputed")
        refs = reference_returns(d, cfg, env)
        done_by_key[key] = d
        log(f"references of {rid}: " + ", ".join(f"{k} {v:.2f}" for k, v in sorted(refs.items())))
    return len(stale)


def _setting_title(task: str, rules: str, variant: str) -> str:
    """A panel's title: the variant, then the task and rule set it ran under (every panel
    says what it shows, also when the experiment has one task)."""
    return f"{variant}\n{task}, {rules} rules"


def experiment_panels(out: Path, plan: Plan, exp, done: set[str]) -> list:
    """The panels of ``exp``'s figure: one per (task, rule set, variant), rows by task and
    rule set, one curve per algorithm with a finished run."""
    from swarm_bench.figures.curves import Curve, Panel

    tasks = sorted({c.task for c in plan.cells if c.experiment == exp.name})
    combos = [(t, r) for t in tasks for r in exp.rules]
    cells = {(c.task, c.rules, c.variant, c.algo): c for c in plan.cells if c.experiment == exp.name}
    panels = []
    for task, rules in combos:
        for v in exp.variants:
            curves, refs = [], {}
            for a in exp.algorithms:
                cell = cells.get((task, rules, v, a))
                if cell is None or cell.run_id not in done:
                    continue
                d = run_dir_of(out, cell.run_id)
                steps, vals = eval_curves(d)
                curves.append(Curve(a, steps, vals))
                refs = refs or _references(d)
            panels.append(Panel(_setting_title(task, rules, v), curves, refs))
    return panels


def normalised_scores(out: Path, plan: Plan, exp, done: set[str], scores: dict[tuple[str, str], np.ndarray]
                      ) -> tuple[dict[str, np.ndarray], list[str]]:
    """``({algo: [n_seeds, n_settings]}, setting names)``: final scores normalised by the
    run's scripted references, 0 = the worse and 1 = the better of the random and greedy
    returns (greedy is not always the better one), on the settings every algorithm finished."""
    from swarm_bench import stats

    cells = {(c.task, c.rules, c.variant, c.algo): c for c in plan.cells if c.experiment == exp.name}
    settings = sorted({k[:3] for k in cells}, key=lambda k: (k[0], exp.rules.index(k[1]),
                                                              exp.variants.index(k[2])))
    cols: dict[str, list[np.ndarray]] = {a: [] for a in exp.algorithms}
    names = []
    for task, rules, v in settings:
        runs = [cells.get((task, rules, v, a)) for a in exp.algorithms]
        if any(c is None or c.run_id not in done or (c.run_id, "final") not in scores for c in runs):
            continue
        refs = _references(run_dir_of(out, runs[0].run_id))
        if "random" not in refs or "greedy" not in refs or not abs(refs["greedy"] - refs["random"]) > 1e-9:
            continue
        lo, hi = sorted((refs["random"], refs["greedy"]))
        if len({scores[(c.run_id, "final")].size for c in runs}) != 1:
            continue  # seeds differ between algorithms: not one score matrix
        for a, c in zip(exp.algorithms, runs, strict=True):
            cols[a].append(np.asarray(stats.normalise(scores[(c.run_id, "final")], lo, hi)))
        names.append(f"{task}, {rules}, {v}")
    if not names:
        return {}, []
    return {a: np.stack(v, axis=1) for a, v in cols.items()}, names


def _save(fig, stem: Path) -> list[Path]:
    from swarm_bench.figures.style import save_figure

    return save_figure(fig, stem)


def _figure_lines(exp_name: str, what: str, alt: str) -> list[str]:
    base = f"figures/{exp_name}-{what}"
    return [f"![{alt}]({base}.png)", "", f"Vector: [{base}.svg]({base}.svg), [{base}.pdf]({base}.pdf)", ""]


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
    # A session of one chunk has no later chunk to subtract (compile_s is None): its
    # compile time is inside its first chunk, counted apart as an upper bound.
    one_chunk = {"sessions": 0, "first_chunk_s": 0.0}
    for rid in sorted(done):
        path = run_dir_of(out, rid) / TIMING_FILE
        if not path.is_file():
            continue
        timed += 1
        for row in read_jsonl(path, what="timing log"):
            for k in keys:
                total[k] += row.get(k) or 0.0
            if row.get("compile_s") is None:
                one_chunk["sessions"] += 1
                one_chunk["first_chunk_s"] += row.get("first_chunk_s") or 0.0
                total["train_s"] -= row.get("first_chunk_s") or 0.0
    sessions = read_jsonl(out / SESSIONS_NAME, what="sessions log")
    summary["timing"] = {"runs_timed": timed, **{k: round(v, 1) for k, v in total.items()},
                         "one_chunk_sessions": one_chunk["sessions"],
                         "one_chunk_first_chunk_s": round(one_chunk["first_chunk_s"], 1),
                         "sessions": sessions}
    if not timed:
        return []
    md = ["## Where the time went", "",
          f"Summed over the {timed} finished runs that logged it (`timing.jsonl`; compilation is the "
          "first chunk's surplus over the median later chunk; worker processes overlap, so sums "
          "exceed wall time):", "",
          "| run wall | compile (training step) | training | evaluation (incl. its compile) | checkpoints |",
          "|---|---|---|---|---|",
          "| " + " | ".join(f"{total[k]:.1f} s" for k in keys) + " |", ""]
    if one_chunk["sessions"]:
        md += [f"{one_chunk['sessions']} training session(s) ran a single chunk, so their compile time "
               f"cannot be told apart from training: their first chunks ({one_chunk['first_chunk_s']:.1f} s, "
               "compile included) are in neither column. Give them several chunks (`chunk_updates` below "
               "the run's update count) to measure it.", ""]
    parents = [s for s in sessions if s.get("process") in ("parent", "single")]
    if parents:
        md += ["Sessions of `experiment run` (wall time): " + ", ".join(
            f"{s['wall_s']:.0f} s ({s.get('workers', 1)} process{'es' if s.get('workers', 1) > 1 else ''})"
            for s in parents), ""]
    return md


def _experiment_figures(out: Path, plan: Plan, exp, done: set[str], scores: dict[tuple[str, str], np.ndarray],
                        rdir: Path, figures: bool, summary: dict[str, Any]) -> list[str]:
    """Markdown of one experiment's figures (panel grid, aggregates); writes them when ``figures``.

    The aggregates' numbers go to ``summary["aggregates"][exp.name]`` either way.
    """
    from swarm_bench.experiments.figures import aggregate_figure, aggregate_stats, experiment_curves_figure

    md: list[str] = ["### Figures", ""]
    panels = experiment_panels(out, plan, exp, done)
    if figures and any(p.curves for p in panels):
        title = exp.title + (f" ({exp.paper})" if exp.paper else "")
        fig = experiment_curves_figure(panels, len(exp.variants), title)
        _save(fig, rdir / "figures" / f"{exp.name}-curves")
        md += ["Learning curves (one panel per setting, one curve per algorithm: IQM over seeds of the "
               "evaluation team return with its 95% bootstrap interval; dashed: greedy, dotted: random):", ""]
        md += _figure_lines(exp.name, "curves", f"{exp.title}: learning curves")
    norm, names = normalised_scores(out, plan, exp, done, scores)
    if norm:
        agg = aggregate_stats(norm)
        summary.setdefault("aggregates", {})[exp.name] = {"settings": names, **agg}
        md += [f"Aggregate over {len(names)} settings (final policy, normalised per setting: 0 = the worse, "
               "1 = the better of the random and greedy policies; IQM over all seed x setting scores, 95% "
               "stratified-bootstrap interval):", "",
               "| algorithm | IQM of normalised score |", "|---|---|"]
        md += [f"| {a} | {r['iqm']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}] |"
               for a, r in agg["iqm"].items()]
        md.append("")
        if figures:
            seeds = {a: int(v.shape[0]) for a, v in norm.items()}
            fig = aggregate_figure(agg, f"{exp.title}: aggregates over {len(names)} settings", len(names),
                                   seeds)
            _save(fig, rdir / "figures" / f"{exp.name}-aggregate")
            md += _figure_lines(exp.name, "aggregate",
                                f"{exp.title}: aggregate IQM, probability of improvement, "
                                "performance profiles")
    return md if len(md) > 2 else []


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
                summary["tables"].append(table)
        md += _experiment_figures(out, plan, exp, done, scores, rdir, figures, summary)
    if plan.claims:
        md += ["## Claims", "",
               "P(X > Y): probability that a run of X scores above a run of Y [95% stratified-bootstrap "
               "interval]; *holds* when the interval lies above 0.5, *reversed* below, else "
               f"*not settled*; with fewer than {MIN_VERDICT_SEEDS} seeds a side, "
               "*not settled (N seeds)*.", "",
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
