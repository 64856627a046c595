"""Entries that copy another entry: the same parameters or the same returns.

Shared by ``validate`` (a folder of submissions: a copy is a problem of the copy) and
``build`` (a flag on the published entry).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from swarm_bench.leaderboard import files
from swarm_bench.leaderboard.board import Board, load_board
from swarm_bench.leaderboard.problems import Problem


def _fingerprints(data: Mapping[str, Any]) -> tuple[dict[str, str], dict[str, str]]:
    """``({params sha256: "task seed k"}, {returns digest: "task seed k"})`` of a submission."""
    params: dict[str, str] = {}
    returns: dict[str, str] = {}
    results = data.get("results")
    if not isinstance(results, Mapping):
        return params, returns
    for task, res in sorted(results.items()):
        seeds = res.get("seeds") if isinstance(res, Mapping) else None
        if not isinstance(seeds, Mapping):
            continue
        for k, entry in sorted(seeds.items()):
            if not isinstance(entry, Mapping):
                continue
            label = f"{task} seed {k}"
            ref = entry.get("params")
            if isinstance(ref, Mapping) and isinstance(ref.get("sha256"), str):
                params.setdefault(ref["sha256"], label)
            rets = entry.get("returns")
            if isinstance(rets, list) and rets:
                # repr of floats is exact, so equal digests mean equal returns lists.
                returns.setdefault(hashlib.sha256(repr(rets).encode()).hexdigest(), label)
    return params, returns


def duplicate_flags(entries: Sequence[tuple[str, Mapping[str, Any], bool]]) -> dict[str, list[str]]:
    """Flags of entries that copy another entry's parameters or returns.

    ``entries``: ``(folder, parsed submission.json, pinned)``. Pinned entries count as the
    originals, then folders in name (= date) order; a later entry that ships a parameter
    file (by sha256) or a seed's returns list equal to an earlier entry's gets a flag
    naming that entry and the task/seed. Returns ``{folder: [flag, ...]}`` (only flagged
    folders).
    """
    seen_params: dict[str, tuple[str, str]] = {}
    seen_returns: dict[str, tuple[str, str]] = {}
    out: dict[str, list[str]] = {}
    for folder, data, _ in sorted(entries, key=lambda e: (not e[2], e[0])):
        params, returns = _fingerprints(data)
        flags = []
        for what, mine, seen in (("parameters", params, seen_params), ("returns", returns, seen_returns)):
            hit = next(((d, label) for d, label in mine.items() if d in seen and seen[d][0] != folder), None)
            if hit is not None:
                other, other_label = seen[hit[0]]
                flags.append(f"duplicate: {hit[1]} has the same {what} as {other} ({other_label})")
            for d, label in mine.items():
                seen.setdefault(d, (folder, label))
        if flags:
            out[folder] = flags
    return out


def add_duplicates(folders: list[Path], board: Board | None, reports: dict[str, list[Problem]]) -> None:
    """Add a problem to every folder that copies another folder's parameters or returns."""
    entries = []
    for c in folders:
        if reports[str(c)]:
            continue  # invalid folders are reported already (a FIFO is never opened: the scan refused it)
        raw = files.read_file_or_none(c, "submission.json")
        if raw is None:
            continue
        data = json.loads(raw)
        b = board or _board_or_none(data.get("board"))
        entries.append((c.name, data, b is not None and b.pin(c.name) is not None))
    by_name = {c.name: str(c) for c in folders}
    for folder, flags in duplicate_flags(entries).items():
        for f in flags:
            reports[by_name[folder]].append(Problem("submission.json", f, "submit your own method's "
                                                    "parameters and evaluation returns, not a copy"))


def _board_or_none(name: Any) -> Board | None:
    try:
        return load_board(name) if isinstance(name, str) else None
    except ValueError:
        return None


