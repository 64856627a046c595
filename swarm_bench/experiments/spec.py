"""Declarative experiment files: a grid of tasks x variants x rule sets x algorithms x seeds.

An experiment file (TOML, e.g. ``experiments/paper.toml``) names a budget, seeds and the
grid; :func:`load_plan` validates it and expands it into :class:`Cell` s, one per
(experiment, task, rule set, variant, algorithm). All seeds of a cell train in ONE run
(the trainer vmaps seeds), so a cell is one compiled program. Layout::

    format = "swarm-bench-experiment-v1"
    title = "..."
    seeds = 10                  # seeds 0..9 (or a list of seeds)
    env_steps = 1_500_000       # per seed
    eval_episodes = 100         # deterministic evaluation episodes per seed and evaluation
    eval_every = 150_000        # optional; default about 10 evaluations per run
    tasks = ["lumberjacks-grid", "catmouse-grid"]
    rules = ["swarm", "paper-code"]
    algorithms = ["ippo-belief", "ippo", "ppo", "ppo-joint", "mappo"]
    [algo_overrides]            # optional: algorithm keys applied to every cell
    [aliases.catmouse-grid]     # optional: generic names -> each task's own parameter
    agents = "n_cats"
    [[experiment]]
    name = "agents"             # a-z, 0-9, -
    title = "Number of agents"
    paper = "Tables 1 and 3"    # optional: what it reproduces
    base = { grid_size = 4, agents = 2 }     # task overrides of every variant
    variants = [{ agents = 2 }, { agents = 3 }]
    labels = ["2 agents", "3 agents"]         # optional
    # optional per experiment: tasks, rules, algorithms, seeds, env_steps
    [[claim]]
    text = "IPPO with Belief beats IPPO"
    x = { algo = "ippo-belief" }              # selects the cells of X ...
    y = { algo = "ippo" }                     # ... and of Y, matched on everything else
    experiments = ["agents"]                  # optional (default: every experiment)
    metric = "final"                          # optional: final | auc | train_max

The ``"paper-code"`` rule set adds ``rules="paper-code"`` and ``max_steps=50`` to the
task overrides (docs/tasks/*.md, "Rule sets"). Unknown keys, tasks, algorithms, aliases
or parameters are a ``ValueError`` of one line naming the file, the place and the fix.
Identical cells of different experiments (the paper's Tables 1 and 2 share one) share
one run directory, so they are trained once.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import tomllib
from pathlib import Path
from typing import Any

from swarm_bench.core.numbers import as_float

FORMAT = "swarm-bench-experiment-v1"
#: Metrics a claim can compare (see swarm_bench.experiments.report).
METRICS = ("final", "auc", "train_max")
#: Task overrides each rule set adds.
RULE_OVERRIDES: dict[str, dict[str, Any]] = {
    "swarm": {}, "paper-code": {"rules": "paper-code", "max_steps": 50}}

_TOP_KEYS = {"format", "title", "seeds", "env_steps", "eval_episodes", "eval_every", "tasks", "rules",
             "algorithms", "algo_overrides", "aliases", "experiment", "claim"}
_EXP_KEYS = {"name", "title", "paper", "base", "variants", "labels", "tasks", "rules", "algorithms",
             "seeds", "env_steps", "paper_scores"}
_CLAIM_KEYS = {"text", "x", "y", "experiments", "metric"}
_SELECT_KEYS = {"algo", "variant", "rules", "task"}
_NAME_RE = re.compile(r"^[a-z0-9][a-z0-9-]*$")


def _for_algorithm(spec, overrides: dict[str, Any], algo: str) -> dict[str, Any]:
    """The task overrides ``algo`` trains with: those of the cell, except that an algorithm
    that reads nothing from communication (no belief: :data:`ALGORITHMS`' third field) gets
    the task's default ``comm_radius``.

    Why: communication reaches a policy only through the belief (docs/tasks/*.md), so IPPO
    at "no communication" and at "communication radius 1" computes the same thing; as two
    runs they were two XLA programs whose float rounding differed, and their scores did
    too (by chance: P(X > Y) 0.26-0.59, never settled). One run makes them tie by
    construction, and costs one training instead of two.
    """
    from swarm_bench.baselines.config import ALGORITHMS
    from swarm_bench.registry import resolved_config

    if "comm_radius" not in overrides or ALGORITHMS[algo][2]:
        return overrides
    return {**overrides, "comm_radius": resolved_config(spec, {}).comm_radius}


@dataclasses.dataclass(frozen=True)
class Cell:
    """One (experiment, task, rule set, variant, algorithm): one run of all its seeds.

    ``task_overrides`` are the task's own parameter names (aliases resolved, rule set
    applied); ``run_id`` identifies what is computed (not the labels), so equal cells of
    different experiments share it.
    """

    experiment: str
    task: str
    rules: str
    variant: str
    algo: str
    task_overrides: tuple[tuple[str, Any], ...]
    algo_overrides: tuple[tuple[str, Any], ...]
    seeds: tuple[int, ...]
    env_steps: int
    eval_episodes: int
    eval_every: int | None

    @property
    def run_id(self) -> str:
        """``<task>-<algo>-<12 hex>``: SHA-256 of everything the run computes."""
        ident = {"task": self.task, "task_overrides": dict(self.task_overrides), "algo": self.algo,
                 "algo_overrides": dict(self.algo_overrides), "seeds": list(self.seeds),
                 "env_steps": self.env_steps, "eval_episodes": self.eval_episodes,
                 "eval_every": self.eval_every}
        digest = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:12]
        return f"{self.task}-{self.algo}-{digest}"

    def labels(self) -> dict[str, str]:
        """The cell's coordinates in the grid (what claims select on)."""
        return {"experiment": self.experiment, "task": self.task, "rules": self.rules,
                "variant": self.variant, "algo": self.algo}


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One experiment of the file: its variants (in order) and its grid axes."""

    name: str
    title: str
    paper: str
    variants: tuple[str, ...]
    tasks: tuple[str, ...]
    rules: tuple[str, ...]
    algorithms: tuple[str, ...]
    #: The paper's own numbers, shown beside ours: ``(task family, algorithm, values)``
    #: with one value per variant (its single run's metric, under its code's rules).
    paper_scores: tuple[tuple[str, str, tuple[float, ...]], ...] = ()

    def paper_score(self, task: str, algo: str, variant: str) -> float | None:
        """The paper's number for one cell (``task`` with or without its version), or ``None``."""
        family = task.rsplit("-v", 1)[0]
        for t, a, values in self.paper_scores:
            if t in (task, family) and a == algo:
                return values[self.variants.index(variant)]
        return None


@dataclasses.dataclass(frozen=True)
class Claim:
    """A pairwise claim "X beats Y": cell selectors and the metric compared."""

    text: str
    x: tuple[tuple[str, str], ...]
    y: tuple[tuple[str, str], ...]
    experiments: tuple[str, ...]
    metric: str


@dataclasses.dataclass(frozen=True)
class Plan:
    """A validated experiment file: its experiments, claims and expanded cells."""

    title: str
    source: str
    experiments: tuple[Experiment, ...]
    claims: tuple[Claim, ...]
    cells: tuple[Cell, ...]

    def runs(self) -> dict[str, list[Cell]]:
        """``run_id -> cells`` sharing that run, in first-appearance order."""
        out: dict[str, list[Cell]] = {}
        for c in self.cells:
            out.setdefault(c.run_id, []).append(c)
        return out

    def to_json(self) -> dict[str, Any]:
        """JSON-ready form (written as ``plan.json`` beside the runs; read by the report)."""
        return {"format": FORMAT, "title": self.title, "source": self.source,
                "experiments": [dataclasses.asdict(e) for e in self.experiments],
                "claims": [dataclasses.asdict(c) for c in self.claims],
                "cells": [dict(dataclasses.asdict(c), run_id=c.run_id) for c in self.cells]}


def plan_from_json(obj: dict[str, Any]) -> Plan:
    """Inverse of :meth:`Plan.to_json` (``ValueError`` for another format)."""
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        raise ValueError(f"not a {FORMAT} plan.json; was the directory written by "
                         "'swarm-bench experiment run'?")
    tup = lambda v: tuple(tuple(x) if isinstance(x, list) else x for x in v)  # noqa: E731
    exps = tuple(Experiment(**{k: (tuple((t, a, tuple(vals)) for t, a, vals in v) if k == "paper_scores" else
                                   tuple(v) if isinstance(v, list) else v) for k, v in e.items()})
                 for e in obj["experiments"])
    claims = tuple(Claim(text=c["text"], x=tup(c["x"]), y=tup(c["y"]), experiments=tuple(c["experiments"]),
                         metric=c["metric"]) for c in obj["claims"])
    cells = tuple(Cell(**{k: (tup(v) if k in ("task_overrides", "algo_overrides") else
                              tuple(v) if k == "seeds" else v) for k, v in c.items() if k != "run_id"})
                  for c in obj["cells"])
    return Plan(title=obj["title"], source=obj["source"], experiments=exps, claims=claims, cells=cells)


def _fail(where: str, msg: str) -> None:
    raise ValueError(f"{where}: {msg}")


def _check_keys(where: str, table: Any, allowed: set[str]) -> None:
    if not isinstance(table, dict):
        _fail(where, f"expected a table, got {type(table).__name__}")
    bad = sorted(set(table) - allowed)
    if bad:
        _fail(where, f"unknown key {bad[0]!r}; valid keys: {', '.join(sorted(allowed))}")


def _names(where: str, value: Any, valid: tuple[str, ...] | list[str], what: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        _fail(where, f"expected a non-empty list of {what} names")
    for v in value:
        if v not in valid:
            _fail(where, f"unknown {what} {v!r}; choose from {', '.join(valid)}")
    if len(set(value)) != len(value):
        _fail(where, f"a {what} is listed twice")
    return tuple(value)


def _paper_scores(where: str, table: Any, tasks: tuple[str, ...], algos: tuple[str, ...],
                  n_variants: int) -> tuple[tuple[str, str, tuple[float, ...]], ...]:
    """``paper_scores.<task>.<algo> = [one number per variant]`` -> sorted triples."""
    _check_keys(f"{where}: paper_scores", table, set(tasks))
    out = []
    for task, per_algo in table.items():
        _check_keys(f"{where}: paper_scores.{task}", per_algo, set(algos))
        for algo, values in per_algo.items():
            if (not isinstance(values, list) or len(values) != n_variants
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)):
                _fail(f"{where}: paper_scores.{task}.{algo}",
                      f"expected {n_variants} numbers, one per variant")
            try:  # the numeric gate (swarm_bench.core.numbers): a 401-digit integer is no score
                out.append((task, algo, tuple(as_float(v, f"paper_scores.{task}.{algo}") for v in values)))
            except ValueError as exc:
                _fail(where, str(exc))
    return tuple(sorted(out))


#: Largest seed value (seeds become PRNG keys as 32-bit data).
MAX_SEED = 2**31 - 1


def _seeds(where: str, value: Any) -> tuple[int, ...]:
    # A cell's seeds train in one run: the same cap as ``swarm-bench train --seeds``.
    from swarm_bench.baselines.create_run import MAX_SEEDS

    if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SEEDS:
        return tuple(range(value))
    if (isinstance(value, list) and value and len(value) <= MAX_SEEDS and len(set(value)) == len(value)
            and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= MAX_SEED for s in value)):
        return tuple(value)
    _fail(where, f"seeds must be a count in [1, {MAX_SEEDS}] or a list of at most {MAX_SEEDS} distinct "
                 f"seeds in [0, {MAX_SEED}]")
    raise AssertionError  # unreachable


def _positive(where: str, value: Any, key: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        _fail(where, f"{key} must be an integer >= 1, got {value!r}")
    return int(value)


def _one_line(exc: Exception) -> str:
    """A config error in one line: its first line, then the valid keys its list names."""
    first, *rest = str(exc).splitlines()
    keys = [line.strip().split(":", 1)[0] for line in rest if line.strip()]
    return f"{first.removesuffix(' Valid keys:')} Valid keys: {', '.join(keys)}" if keys else first


def _resolve_overrides(where: str, task: str, raw: dict[str, Any], aliases: dict[str, str]) -> dict[str, Any]:
    """Alias names -> the task's parameter names; two names for one parameter is an error."""
    out: dict[str, Any] = {}
    for k, v in raw.items():
        name = aliases.get(k, k)
        if name in out:
            _fail(where, f"{k!r} and another key both set {task} parameter {name!r}; keep one")
        out[name] = v
    return out


def load_plan(path: str | Path, seeds: int | None = None, env_steps: int | None = None) -> Plan:
    """Read, validate and expand an experiment file into a :class:`Plan`.

    ``seeds`` / ``env_steps`` replace the file's budget everywhere (quick runs of a full
    file: ``--seeds 2 --steps 20000``). Every cell's overrides are checked against the
    task and algorithm configs here, before anything trains.
    """
    import swarm_bench
    from swarm_bench.baselines.config import ALGORITHMS, JOINT_ACTION_ALGORITHMS, algo_config
    from swarm_bench.baselines.policy import check_joint_action_space
    from swarm_bench.registry import resolve, resolved_config, task_ids

    path = Path(path)
    src = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{src}: no such experiment file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{src}: not valid TOML ({exc})") from None
    except RecursionError:  # tomllib recurses once per level: thousands of [[[ ... or {a={a=...
        raise ValueError(f"{src}: arrays or tables nested too deeply for an experiment file (its values are "
                         "at most a few levels deep); fix the file") from None
    _check_keys(src, raw, _TOP_KEYS)
    if raw.get("format") != FORMAT:
        _fail(src, f"format must be {FORMAT!r} (got {raw.get('format')!r})")
    families = sorted({t.rsplit('-v', 1)[0] for t in task_ids()} | set(task_ids()))
    top_tasks = _names(f"{src}: tasks", raw.get("tasks"), families, "task")
    top_rules = _names(f"{src}: rules", raw.get("rules", ["swarm"]), list(RULE_OVERRIDES), "rule set")
    top_algos = _names(f"{src}: algorithms", raw.get("algorithms"), list(ALGORITHMS), "algorithm")
    top_seeds = _seeds(f"{src}: seeds", raw.get("seeds", 1)) if seeds is None else _seeds("--seeds", seeds)
    top_steps = _positive(src, raw.get("env_steps"), "env_steps") if env_steps is None else \
        _positive("--steps", env_steps, "env_steps")
    eval_episodes = _positive(src, raw.get("eval_episodes", 100), "eval_episodes")
    eval_every = raw.get("eval_every")
    if eval_every is not None:
        eval_every = _positive(src, eval_every, "eval_every")
    algo_ov = raw.get("algo_overrides", {})
    _check_keys(f"{src}: algo_overrides", algo_ov, set(algo_ov))
    aliases = raw.get("aliases", {})
    _check_keys(f"{src}: aliases", aliases, set(families))
    for t, table in aliases.items():
        _check_keys(f"{src}: aliases.{t}", table, set(table))
    exps_raw = raw.get("experiment")
    if not isinstance(exps_raw, list) or not exps_raw:
        _fail(src, "needs at least one [[experiment]] table")

    experiments, cells, names = [], [], set()
    for i, e in enumerate(exps_raw):
        where = f"{src}: experiment {i + 1}"
        _check_keys(where, e, _EXP_KEYS)
        name = e.get("name")
        if not isinstance(name, str) or not _NAME_RE.match(name):
            _fail(where, f"name must match {_NAME_RE.pattern} (got {name!r})")
        if name in names:
            _fail(where, f"experiment name {name!r} is used twice")
        names.add(name)
        where = f"{src}: experiment {name!r}"
        base = e.get("base", {})
        _check_keys(f"{where}: base", base, set(base))
        variants = e.get("variants", [{}])
        if not isinstance(variants, list) or not variants:
            _fail(where, "variants must be a non-empty list of tables of task overrides")
        labels = e.get("labels") or [", ".join(f"{k}={v}" for k, v in vt.items()) or "default"
                                     for vt in variants]
        if not isinstance(labels, list) or len(labels) != len(variants) or len(set(labels)) != len(labels):
            _fail(where, f"labels must be {len(variants)} distinct names, one per variant")
        tasks = _names(f"{where}: tasks", e["tasks"], families, "task") if "tasks" in e else top_tasks
        rules = _names(f"{where}: rules", e["rules"], list(RULE_OVERRIDES), "rule set") if "rules" in e \
            else top_rules
        algos = _names(f"{where}: algorithms", e["algorithms"], list(ALGORITHMS), "algorithm") \
            if "algorithms" in e else top_algos
        exp_seeds = top_seeds if seeds is not None or "seeds" not in e else \
            _seeds(f"{where}: seeds", e["seeds"])
        exp_steps = top_steps if env_steps is not None or "env_steps" not in e else \
            _positive(where, e["env_steps"], "env_steps")
        experiments.append(Experiment(name=name, title=str(e.get("title", name)),
                                      paper=str(e.get("paper", "")), variants=tuple(labels), tasks=tasks,
                                      rules=rules, algorithms=algos,
                                      paper_scores=_paper_scores(where, e.get("paper_scores", {}), tasks,
                                                                 algos, len(labels))))
        for task in tasks:
            spec = resolve(task)
            task_aliases = aliases.get(task, aliases.get(spec.name, {}))
            for rule in rules:
                for vt, label in zip(variants, labels, strict=True):
                    vwhere = f"{where}, task {task}, rules {rule}, variant {label!r}"
                    if not isinstance(vt, dict):
                        _fail(vwhere, "a variant must be a table of task overrides")
                    ov = _resolve_overrides(vwhere, task, {**base, **vt}, task_aliases)
                    ov = {**ov, **RULE_OVERRIDES[rule]}
                    try:
                        resolved_config(spec, ov)
                        for algo in algos:
                            algo_config(algo, dict(algo_ov))
                        if JOINT_ACTION_ALGORITHMS & set(algos):
                            env = swarm_bench.make(spec.task_id, **ov)
                            for algo in sorted(JOINT_ACTION_ALGORITHMS & set(algos)):
                                check_joint_action_space(algo, env.action_space, env.num_agents)
                    except ValueError as exc:
                        _fail(vwhere, _one_line(exc))
                    for algo in algos:
                        cells.append(Cell(experiment=name, task=spec.task_id, rules=rule, variant=label,
                                          algo=algo, task_overrides=tuple(sorted(
                                              _for_algorithm(spec, ov, algo).items())),
                                          algo_overrides=tuple(sorted(algo_ov.items())), seeds=exp_seeds,
                                          env_steps=exp_steps, eval_episodes=eval_episodes,
                                          eval_every=eval_every))
    claims = []
    for i, c in enumerate(raw.get("claim", [])):
        where = f"{src}: claim {i + 1}"
        _check_keys(where, c, _CLAIM_KEYS)
        if not isinstance(c.get("text"), str) or not c["text"]:
            _fail(where, "text (the claim in words) is required")
        for side in ("x", "y"):
            _check_keys(f"{where}: {side}", c.get(side), _SELECT_KEYS)
            if not c[side]:
                _fail(f"{where}: {side}", f"select at least one of {', '.join(sorted(_SELECT_KEYS))}")
        if set(c["x"]) != set(c["y"]):
            _fail(where, "x and y must select on the same keys (e.g. both algo)")
        exps = c.get("experiments", [e.name for e in experiments])
        _names(f"{where}: experiments", exps, [e.name for e in experiments], "experiment")
        metric = c.get("metric", "final")
        if metric not in METRICS:
            _fail(where, f"unknown metric {metric!r}; choose from {', '.join(METRICS)}")
        claims.append(Claim(text=c["text"], x=tuple(sorted(c["x"].items())), y=tuple(sorted(c["y"].items())),
                            experiments=tuple(exps), metric=metric))
    return Plan(title=str(raw.get("title", path.stem)), source=src, experiments=tuple(experiments),
                claims=tuple(claims), cells=tuple(cells))
