"""Entries that copy another entry: the same policy parameters or the same returns, nearly.

Shared by ``validate`` (a folder of submissions: a copy is a problem) and ``build`` (a flag
on the published entry).

**What counts as the same** (near-duplicates, issue 33: a copy of the IPPO baseline with
1e-9 added to one return per seed and one extra safetensors metadata key passed):

- parameters by the digest of the *decoded tensors* (each tensor's name, dtype, shape and
  bytes: :func:`.params_io.tensors_digest`), never by the file's bytes, so re-saving a file
  with other metadata or another header layout changes nothing; a file that cannot be read
  falls back to the sha256 its entry claims;
- returns by a seed's returns *rounded* to :data:`RETURN_DECIMALS` decimals and *sorted*, so
  perturbing a return below that precision, or reordering episodes, changes nothing. Lists
  whose returns are all equal are left out (they are the plausibility check's concern,
  :mod:`.claims`, and two honest entries that never score would match).

**Which entry is the original.** A folder's date and name are the submitter's own and any
date parses, so they prove nothing (``20000101_thief`` used to win over the honest entry
it copied). The only evidence no submitter controls is the board: an entry the maintainers
pinned (baseline or verified, :mod:`.trust`) is the original of any unpinned entry that
matches it. Between unpinned entries the files cannot tell which came first, so *every*
one of them is flagged, each naming the others; the maintainers decide (by the pull
requests' order, which they can see and the files cannot) and pin the original.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from swarm_bench.leaderboard import files
from swarm_bench.leaderboard.board import Board, load_board
from swarm_bench.leaderboard.problems import Problem, one_line

#: Returns are compared rounded to this many decimals (1e-9 noise is no new result).
RETURN_DECIMALS = 3

_FIX = "submit your own method's parameters and evaluation returns, not a copy"


def returns_fingerprint(rets: Sequence[Any]) -> str | None:
    """Digest of a seed's returns rounded to :data:`RETURN_DECIMALS` and sorted (None: not comparable).

    None for an empty list, a list with a non-number, or one whose returns are all equal.
    """
    if not rets or any(isinstance(r, bool) or not isinstance(r, int | float) for r in rets):
        return None
    try:
        vals = sorted(round(float(r), RETURN_DECIMALS) + 0.0 for r in rets)  # + 0.0: -0.0 == 0.0
    except (OverflowError, ValueError):
        return None
    if vals[0] == vals[-1]:
        return None
    return hashlib.sha256(json.dumps(vals).encode()).hexdigest()


def tensor_digests(folder: str | Path, data: Mapping[str, Any]) -> dict[str, str]:
    """``{params file: digest of its decoded tensors}`` for the parameter files ``data`` references.

    Files are read through the bounded reader; one that is absent, unsafe or not valid
    safetensors is left out (validate reports it; build's fingerprint falls back to the claim).
    """
    from swarm_bench.leaderboard.params_io import read_params_bytes, tensors_digest

    out: dict[str, str] = {}
    for _, _, entry in _seed_entries(data):
        ref = entry.get("params")
        rel = ref.get("file") if isinstance(ref, Mapping) else None
        if not isinstance(rel, str) or rel in out or not files._PARAMS_FILE_RE.match(rel):
            continue
        raw = files.read_file_or_none(Path(folder), rel)
        if raw is None:
            continue
        try:
            out[rel] = tensors_digest(read_params_bytes(raw, rel)[0])
        except ValueError:
            continue
    return out


def _seed_entries(data: Mapping[str, Any]):
    results = data.get("results")
    if not isinstance(results, Mapping):
        return
    for task, res in sorted(results.items()):
        seeds = res.get("seeds") if isinstance(res, Mapping) else None
        if not isinstance(seeds, Mapping):
            continue
        for k, entry in sorted(seeds.items()):
            if isinstance(entry, Mapping):
                yield task, k, entry


def fingerprints(data: Mapping[str, Any], digests: Mapping[str, str] | None = None
                 ) -> tuple[dict[str, str], dict[str, str]]:
    """``({parameters fingerprint: "task seed k"}, {returns fingerprint: "task seed k"})``.

    ``digests``: :func:`tensor_digests` of the folder (the claimed sha256 stands in for a
    file without one).
    """
    params: dict[str, str] = {}
    returns: dict[str, str] = {}
    for task, k, entry in _seed_entries(data):
        label = f"{task} seed {k}"
        ref = entry.get("params")
        if isinstance(ref, Mapping):
            d = (digests or {}).get(ref.get("file")) if isinstance(ref.get("file"), str) else None
            if d is not None:
                params.setdefault("tensors:" + d, label)
            elif isinstance(ref.get("sha256"), str):
                params.setdefault("sha256:" + ref["sha256"], label)
        rets = entry.get("returns")
        fp = returns_fingerprint(rets) if isinstance(rets, list) else None
        if fp is not None:
            returns.setdefault(fp, label)
    return params, returns


def duplicate_flags(entries: Sequence[tuple]) -> dict[str, list[str]]:
    """Flags of entries whose parameters or returns match another entry's (see the module doc).

    ``entries``: ``(folder, parsed submission.json, pinned)`` or ``(folder, data, pinned,
    tensor digests)``. An unpinned entry matching a pinned one is flagged as its copy; unpinned
    entries matching each other are all flagged (which came first is undecidable from the
    files); pinned entries are never flagged. Returns ``{folder: [flag, ...]}`` (flagged only).
    """
    seen: dict[tuple[str, str], list[tuple[str, str, bool]]] = {}
    prints = []
    for e in entries:
        folder, data, pinned = e[0], e[1], e[2]
        params, returns = fingerprints(data, e[3] if len(e) > 3 else None)
        prints.append((folder, pinned, {"parameters": params, "returns": returns}))
        for what, mine in (("parameters", params), ("returns", returns)):
            for fp, label in mine.items():
                hits = seen.setdefault((what, fp), [])
                if all(h[0] != folder for h in hits):
                    hits.append((folder, label, pinned))
    out: dict[str, list[str]] = {}
    for folder, pinned, mine in sorted(prints, key=lambda p: p[0]):
        if pinned:
            continue
        for what in ("parameters", "returns"):
            # The entry's first matching seed, in its own task/seed order: one flag per kind.
            for fp, label in mine[what].items():
                others = [h for h in seen[(what, fp)] if h[0] != folder]
                if not others:
                    continue
                originals = sorted(h for h in others if h[2])
                if originals:
                    text = f"duplicate: {label} has the same {what} as {originals[0][0]} ({originals[0][1]})"
                else:
                    names = ", ".join(f"{f} ({lab})" for f, lab, _ in sorted(others))
                    text = (f"duplicate: {label} has the same {what} as {names}; neither is pinned by the "
                            "board, so which came first cannot be told from the files (folder dates are the "
                            "submitters' own): the maintainers pin the original")
                out.setdefault(folder, []).append(text)
                break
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
        entries.append((c.name, data, b is not None and b.pin(c.name) is not None, tensor_digests(c, data)))
    by_name = {c.name: str(c) for c in folders}
    for folder, flags in duplicate_flags(entries).items():
        for f in flags:
            reports[by_name[folder]].append(Problem("submission.json", one_line(f), _FIX))


def _board_or_none(name: Any) -> Board | None:
    try:
        return load_board(name) if isinstance(name, str) else None
    except ValueError:
        return None
