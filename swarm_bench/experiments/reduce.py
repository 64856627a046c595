"""What a finished experiment run is reduced to when it ends, so its big logs never travel.

A run of the paper's grid writes ``train_episodes.jsonl`` (every training episode's team
return per seed: tens of MB over a grid), ``metrics.jsonl`` and checkpoints. The report
needs only a few numbers of them: the paper's metric (the best mean over 500 consecutive
training episodes, per seed), the evaluation curve points and the timing rows. The runner
computes these into ``reductions.json`` as soon as a run finishes (:func:`write_reductions`),
and :func:`slim_copy` copies the files the report reads, so a GPU job can carry every
finished run of a grid from one machine to the next in a few MB.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from swarm_bench.core.io import atomic_write_json, read_jsonl

#: The paper's metric: the best mean over this many consecutive training episodes.
PAPER_WINDOW = 500
REDUCTIONS_FILE = "reductions.json"
#: The format tag of ``reductions.json`` (bumped when its meaning changes).
FORMAT = "swarm-bench-reductions-v1"
#: Files of a run directory the report and the board read (everything but checkpoints and the
#: per-episode training log, whose numbers are in ``reductions.json``; the report redraws
#: every curve, so the learning-curve PNG stays behind too).
SLIM_FILES = ("config.json", "eval.json", "eval_history.jsonl", "timing.jsonl", "reference_returns.json",
              "experiment_done.json", REDUCTIONS_FILE)


def best_window_mean(returns: np.ndarray, window: int = PAPER_WINDOW) -> float:
    """Best mean of ``window`` consecutive entries of ``returns`` ``[E]`` (all of them when
    ``E < window``); ``ValueError`` when ``E == 0``. Float64 prefix sums: exact enough for
    any episode count a run can log."""
    r = np.asarray(returns, np.float64).ravel()
    if r.size == 0:
        raise ValueError("no training episode ended")
    w = min(window, r.size)
    c = np.concatenate([[0.0], np.cumsum(r)])
    return float(np.max((c[w:] - c[:-w]) / w))


def episode_returns(run_dir: Path) -> list[np.ndarray]:
    """Per seed (``config.json`` order), the team returns ``[E_seed]`` of every training
    episode in ``train_episodes.jsonl``, in training order."""
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    per_seed: list[list[float]] = [[] for _ in cfg["seeds"]]
    path = run_dir / "train_episodes.jsonl"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no train_episodes.jsonl (trained before episodes were logged)")
    for row in read_jsonl(path, what="run log"):
        for acc, rets in zip(per_seed, row["team_return"], strict=True):
            acc.extend(rets)
    return [np.asarray(r, np.float64) for r in per_seed]


def compute_reductions(run_dir: Path, window: int = PAPER_WINDOW) -> dict[str, Any]:
    """The reductions of one finished run (see the module docstring).

    ``train_max``: ``[n_seeds]`` best ``window``-episode mean team return (None for a seed
    that finished no training episode); ``train_episodes``: episodes per seed;
    ``train_last``: mean team return of each seed's last ``window`` training episodes.
    """
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    try:
        rets = episode_returns(run_dir)
    except ValueError:
        rets = None
    out: dict[str, Any] = {"format": FORMAT, "window": window, "seeds": [int(s) for s in cfg["seeds"]]}
    if rets is not None:
        out["train_max"] = [best_window_mean(r, window) if r.size else None for r in rets]
        out["train_last"] = [float(r[-window:].mean()) if r.size else None for r in rets]
        out["train_episodes"] = [int(r.size) for r in rets]
    return out


def write_reductions(run_dir: Path, window: int = PAPER_WINDOW) -> dict[str, Any]:
    """Compute :func:`compute_reductions` and write it to ``run_dir/reductions.json`` atomically."""
    red = compute_reductions(run_dir, window)
    atomic_write_json(Path(run_dir) / REDUCTIONS_FILE, red)
    return red


def read_train_max(run_dir: Path, window: int = PAPER_WINDOW) -> np.ndarray | None:
    """``[n_seeds]`` paper's metric from ``reductions.json``, or None when the file is absent,
    of another window or format, or lacks a seed's value (then the caller reads the episodes)."""
    path = Path(run_dir) / REDUCTIONS_FILE
    try:
        red = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(red, dict) or red.get("format") != FORMAT or red.get("window") != window:
        return None
    vals = red.get("train_max")
    if not isinstance(vals, list) or not vals or any(not isinstance(v, (int, float)) for v in vals):
        return None
    arr = np.asarray(vals, np.float64)
    return arr if np.all(np.isfinite(arr)) else None


def slim_copy(run_dir: Path, dest: Path) -> int:
    """Copy the :data:`SLIM_FILES` of ``run_dir`` that exist into ``dest`` (created); returns
    the bytes copied. Only regular files are copied: a link is never followed."""
    run_dir, dest = Path(run_dir), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    total = 0
    for name in SLIM_FILES:
        src = run_dir / name
        if src.is_file() and not src.is_symlink():
            shutil.copyfile(src, dest / name)
            total += src.stat().st_size
    return total
