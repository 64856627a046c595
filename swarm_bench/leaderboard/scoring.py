"""Leaderboard scoring: fixed normalisation, IQM with stratified-bootstrap intervals, ranks.

For every entry (one submission on one board):

1. **Seed score per task.** A seed's raw score on a task is the mean of that seed's
   ``returns`` list (per-episode ``team_return`` of the final policy on the public
   evaluation keys). It is normalised with the board's *fixed* references,
   ``(x - random) / (reference - random)`` (0 = uniform-random policy, 1 = reference
   baseline). The anchors come from the board file only, never from the entries, so one
   entry's numbers never depend on which other entries exist.
2. **Per-task IQM** over seeds with a bootstrap interval, and the **aggregate IQM** over
   all seed x task scores with a *stratified* bootstrap interval (seeds resampled inside
   every task), as rliable recommends (:mod:`swarm_bench.stats`).
3. **Probability of improvement** ``P(entry > leader)``, averaged over tasks, with a
   stratified (independent) bootstrap interval.
4. **Ranks.** Only entries of a ranked tier (``baseline``, ``verified``: pinned by the
   maintainers, :mod:`.trust`) are ranked; ``reported`` claims follow them, unranked
   (``rank`` None), whatever their scores. Ranked entries are sorted by aggregate IQM
   (ties: folder name). The first entry
   anchors rank 1 and every following entry whose aggregate interval overlaps the
   anchor's interval shares that rank; the first entry that does not overlap becomes the
   next anchor, with rank = its 1-based position (competition ranking "1, 1, 3"), and so
   on. Groups are contiguous in the sorted order, so ranks never decrease down the table.

Every bootstrap uses the fixed seed :data:`BOOTSTRAP_SEED`, so a rebuild gives the same
numbers bit for bit. Tiers: :func:`assign_tier`.
Every entry carries ``flags`` (e.g. duplicates, :func:`.duplicates.duplicate_flags`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarm_bench import stats
from swarm_bench.core import numbers
from swarm_bench.leaderboard import trust
from swarm_bench.leaderboard.board import Board
from swarm_bench.leaderboard.bounds import return_problem
from swarm_bench.leaderboard.trust import RANKED_TIERS, TIERS, VERIFICATION_FORMAT, sha256_hex  # noqa: F401

#: Seed of every leaderboard bootstrap (fixed so builds are reproducible).
BOOTSTRAP_SEED = 20261214
#: Bootstrap replicates per interval.
N_BOOT = 10_000
#: 1 - confidence level of every interval.
ALPHA = 0.05


@dataclasses.dataclass(frozen=True)
class SubmissionInput:
    """One submission to score: its parsed ``submission.json``, folder name, tier and flags."""

    folder: str
    data: Mapping[str, Any]
    tier: str
    flags: tuple[str, ...] = ()
    #: The board pins a verification record whose ``--retrain`` reproduced every task: the
    #: claimed env steps were trained again by the maintainers (else: the submitter's claim).
    retrained: bool = False


def assign_tier(folder: str, board: Board, submission_bytes: bytes,
                verification_bytes: bytes | None) -> str:
    """Tier of a submission: ``"baseline"``, ``"verified"`` or ``"reported"``.

    Only the board's ``[[pinned]]`` tables grant a tier, and only while the folder's
    ``submission.json`` (and pinned ``verification.json``) bytes hash to the pin; a
    verification record the board does not pin counts for nothing
    (:func:`.trust.check_pin`, which also says why).
    """
    return trust.check_pin(folder, board, submission_bytes, verification_bytes)[0]


def _seed_keys(seeds: Any, where: str) -> list[str]:
    if not isinstance(seeds, Mapping) or not seeds:
        raise ValueError(f"{where}: 'seeds' must be a non-empty object seed -> {{returns: [...]}}")
    try:
        order = sorted(seeds, key=int)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: seed keys must be integers written as strings, "
                         f"got {sorted(seeds)}") from None
    if [int(k) for k in order] != list(range(len(order))) or any(str(int(k)) != k for k in order):
        raise ValueError(f"{where}: seeds must be exactly '0'..'{len(order) - 1}', got {order}")
    return order


def seed_mean_returns(result: Mapping[str, Any], where: str = "result",
                      return_range: tuple[float, float] | None = None) -> np.ndarray:
    """Per-seed mean return ``[n_seeds]`` (seed order 0..N-1) of one task's ``result`` object.

    A seed's value is the mean of its ``returns`` list. ``ValueError`` when seeds are not
    exactly ``"0".."N-1"``, a ``returns`` list is empty or has non-finite values, or (with
    ``return_range``, the board task's) a return lies outside what the task can pay; each
    return is checked before any float conversion, so no integer can overflow it.
    """
    if not isinstance(result, Mapping):
        raise ValueError(f"{where}: expected an object, got {type(result).__name__}")
    seeds = result.get("seeds")
    out = []
    for k in _seed_keys(seeds, where):
        rets = seeds[k].get("returns") if isinstance(seeds[k], Mapping) else None
        if not isinstance(rets, list) or not rets:
            raise ValueError(f"{where}: seed {k} needs a non-empty 'returns' list")
        if any(isinstance(r, bool) or not isinstance(r, int | float) for r in rets):
            raise ValueError(f"{where}: seed {k} 'returns' must hold numbers only")
        if return_range is not None:
            for i, r in enumerate(rets):
                why = return_problem(r, *return_range)
                if why is not None:
                    raise ValueError(f"{where}: seed {k} return [{i}] {why}; run 'swarm-bench leaderboard "
                                     "validate' on the folder")
        elif any(isinstance(r, int) and abs(r) > 2 ** 1000 for r in rets):
            raise ValueError(f"{where}: seed {k} 'returns' holds an integer too large to be a return")
        a = np.asarray(rets, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{where}: seed {k} 'returns' has NaN or inf values")
        out.append(float(a.mean()))
    return np.asarray(out, dtype=np.float64)


def _text(obj: Any, *keys: str) -> str:
    for k in keys:
        obj = obj.get(k) if isinstance(obj, Mapping) else None
    return obj if isinstance(obj, str) else ""


def _number(v: Any) -> float | int | None:
    """``v`` when it passes the numeric gate (:mod:`swarm_bench.core.numbers`), else None.

    ``math.isfinite(10**400)`` raises ``OverflowError``: the gate compares exactly instead.
    """
    return None if numbers.problem(v) is not None else v


def score_submission(board: Board, sub: SubmissionInput, n_boot: int = N_BOOT,
                     seed: int = BOOTSTRAP_SEED) -> dict[str, Any]:
    """Scores of one entry (everything except rank and PoI, which need the other entries).

    Returns a JSON-ready dict: ``folder``, ``tier``, ``method`` {name, slug, description},
    ``code`` {url, commit}, ``licence``, ``n_seeds``, ``env_steps`` {task: per seed},
    ``env_steps_per_seed`` (sum over the board's tasks), ``env_steps_checked`` ("retrained" when a
    pinned ``verify --retrain`` record reproduced every task, else "claimed"),
    ``wall_clock_s`` {task: s or None},
    ``tasks`` {task: {seed_mean_return [n_seeds], seed_score [n_seeds], iqm, ci}} in board
    order, ``aggregate`` {iqm, ci}, and the seed x task score matrix under ``scores``
    (``[n_seeds][n_tasks]``, board task order). ``ValueError`` names the folder and the
    problem when the submission lacks a board task or seed counts differ between tasks.
    """
    if sub.tier not in TIERS:
        raise ValueError(f"{sub.folder}: unknown tier {sub.tier!r}; use one of {TIERS}")
    data = sub.data
    if data.get("board") != board.name:
        raise ValueError(f"{sub.folder}: submission is for board {data.get('board')!r}, not {board.name!r}")
    results = data.get("results")
    if not isinstance(results, Mapping):
        raise ValueError(f"{sub.folder}: submission.json has no 'results' object")
    missing = [t for t in board.task_ids if t not in results]
    if missing:
        raise ValueError(f"{sub.folder}: no results for board task(s) {missing}; a submission must cover "
                         "every task of the board")
    columns, tasks, env_steps, wall = [], {}, {}, {}
    for t in board.tasks:
        where = f"{sub.folder}: results[{t.id!r}]"
        raw = seed_mean_returns(results[t.id], where, t.return_range)
        if columns and raw.size != columns[0].size:
            raise ValueError(f"{where}: has {raw.size} seeds but {board.tasks[0].id} has {columns[0].size}; "
                             "use the same seeds on every task")
        score = stats.normalise(raw, t.reference.random, t.reference.reference)
        columns.append(score)
        tasks[t.id] = {"seed_mean_return": [float(v) for v in raw], "seed_score": [float(v) for v in score]}
        steps = _number(results[t.id].get("env_steps"))
        if steps is None or int(steps) != steps:
            raise ValueError(f"{where}: 'env_steps' must be an integer (env steps per seed)")
        env_steps[t.id] = int(steps)
        w = _number(results[t.id].get("wall_clock_s"))
        wall[t.id] = None if w is None else float(w)
    scores = np.stack(columns, axis=1)  # [n_seeds, n_tasks]
    agg = stats.aggregate_iqm_ci(scores, n_boot=n_boot, seed=seed, alpha=ALPHA)
    for i, t in enumerate(board.task_ids):
        tasks[t]["iqm"] = agg["task_iqm"][i]
        tasks[t]["ci"] = agg["task_ci"][i]
    return {
        "folder": sub.folder,
        "tier": sub.tier,
        "method": {"name": _text(data, "method", "name") or sub.folder,
                   "slug": _text(data, "method", "slug"),
                   "description": _text(data, "method", "description")},
        "code": {"url": _text(data, "code", "url"), "commit": _text(data, "code", "commit")},
        "licence": _text(data, "licence"),
        "n_seeds": int(scores.shape[0]),
        "env_steps": env_steps,
        "env_steps_per_seed": int(sum(env_steps.values())),
        "env_steps_checked": "retrained" if sub.retrained else "claimed",
        "wall_clock_s": wall,
        "tasks": tasks,
        "aggregate": {"iqm": agg["iqm"], "ci": agg["ci"]},
        "flags": list(sub.flags),
        "scores": scores.tolist(),
    }


def _overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    """Closed intervals ``[a0, a1]`` and ``[b0, b1]`` share at least one point."""
    return max(a[0], b[0]) <= min(a[1], b[1])


def assign_ranks(intervals: Sequence[Sequence[float]]) -> list[int]:
    """Ranks of entries already sorted best first, from their aggregate intervals.

    The first entry anchors rank 1; each following entry whose interval overlaps the
    current anchor's shares the anchor's rank; the first one that does not becomes the
    new anchor with rank = its 1-based position. ``[[0, 2], [1, 3], [2.5, 4]]`` ranks
    ``[1, 1, 3]`` (the third overlaps the second but not the anchor, the first).
    """
    ranks: list[int] = []
    anchor = None
    for i, iv in enumerate(intervals):
        if anchor is None or not _overlap(intervals[anchor], iv):
            anchor = i
        ranks.append(anchor + 1)
    return ranks


def score_entries(board: Board, submissions: Sequence[SubmissionInput], n_boot: int = N_BOOT,
                  seed: int = BOOTSTRAP_SEED) -> list[dict[str, Any]]:
    """Score, rank and compare every submission; returns the entries in table order.

    Each entry is :func:`score_submission`'s dict plus ``rank`` and ``poi_vs_leader``:
    ``{"p", "ci"}`` for P(entry > leader) averaged over tasks with its stratified-bootstrap
    interval, None for the leader itself. Ranked-tier entries come first, sorted by
    aggregate IQM (highest first, ties by folder name) and ranked by :func:`assign_ranks`;
    ``reported`` entries follow in the same order with ``rank`` None (never above a
    ranked one). The leader is the first ranked entry. Folder names must be unique.
    ``ValueError`` lists every submission that cannot be scored.
    """
    folders = [s.folder for s in submissions]
    dup = sorted({f for f in folders if folders.count(f) > 1})
    if dup:
        raise ValueError(f"submission folder(s) {dup} given more than once")
    entries, errors = [], []
    for s in submissions:
        try:
            entries.append(score_submission(board, s, n_boot=n_boot, seed=seed))
        except ValueError as exc:
            errors.append(str(exc))
    if errors:
        raise ValueError(f"{len(errors)} submission(s) cannot be scored:\n  " + "\n  ".join(errors))
    entries.sort(key=lambda e: (e["tier"] not in RANKED_TIERS, -e["aggregate"]["iqm"], e["folder"]))
    ranked = [e for e in entries if e["tier"] in RANKED_TIERS]
    for e, r in zip(ranked, assign_ranks([e["aggregate"]["ci"] for e in ranked]), strict=True):
        e["rank"] = r
    for e in entries[len(ranked):]:
        e["rank"] = None
        e["poi_vs_leader"] = None
    if ranked:
        leader = np.asarray(ranked[0]["scores"])
        ranked[0]["poi_vs_leader"] = None
        for e in entries[1:]:
            poi = stats.average_probability_of_improvement_ci(
                np.asarray(e["scores"]), leader, n_boot=n_boot, seed=seed + 1, alpha=ALPHA)
            e["poi_vs_leader"] = {"p": poi["p"], "ci": poi["ci"]}
    return entries


def profile_taus(entries: Sequence[Mapping[str, Any]], n: int = 101) -> np.ndarray:
    """Threshold grid for performance profiles: ``n`` points covering [0, 1] and every score.

    From ``min(0, lowest score)`` to ``max(1.25, highest score)``, both rounded outward to
    0.05, so the plot always shows the random (0) and reference (1) levels.
    """
    vals = [v for e in entries for row in e["scores"] for v in row]
    lo = min([0.0, *vals])
    hi = max([1.25, *vals])
    lo, hi = math.floor(lo * 20) / 20, math.ceil(hi * 20) / 20
    return np.linspace(lo, hi, n)


def performance_profiles(entries: Sequence[Mapping[str, Any]], taus: Any, n_boot: int = N_BOOT,
                         seed: int = BOOTSTRAP_SEED) -> list[dict[str, Any]]:
    """:func:`swarm_bench.stats.performance_profile_ci` of every entry on the grid ``taus``."""
    return [stats.performance_profile_ci(np.asarray(e["scores"]), taus, n_boot=n_boot, seed=seed + 2,
                                         alpha=ALPHA) for e in entries]
