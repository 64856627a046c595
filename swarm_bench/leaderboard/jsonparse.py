"""Strict JSON for submitted files: UTF-8, bounded depth, no duplicate keys, every number gated.

:func:`parse_json_strict` (``validate``, ``verify``) reports every defect as a problem and
goes on; :func:`parse_json_bytes` (``build``) refuses the file with the first one. Both are
the same parse: the text's depth and key count are bounded first (:mod:`.jsonlimits`),
then ``json`` reads it with duplicate keys remembered and ``NaN``/``Infinity`` literals
kept as markers, and every number goes through the numeric gate
(:func:`swarm_bench.core.numbers.problem`): a non-finite literal, a float that overflowed
(``1e400``) or an integer beyond :data:`~swarm_bench.core.numbers.MAX_MAGNITUDE`
(``10**400``, which crashed ``build``'s ``math.isfinite`` and ``validate``'s config check) is
a problem at its JSON path and becomes NaN in the result, so no later check ever sees it.
Every string, key or value, goes through :func:`unsafe_char`: an invisible or bidirectional
control character (a zero-width space, U+202E) is a problem at its path, so no name reaches
the board's Markdown, HTML or CSV showing something other than what it says.
"""

from __future__ import annotations

import gc
import json
import math
from typing import Any

from swarm_bench.core import numbers
from swarm_bench.leaderboard.jsonlimits import depth_problem
from swarm_bench.leaderboard.problems import Problems
from swarm_bench.leaderboard.problems import child as _child

#: At most this many number problems (NaN, ...) are listed one by one; the rest are counted.
MAX_LISTED_NUMBER_PROBLEMS = 50


class _NonFinite:
    """Stands in for a ``NaN``/``Infinity``/``-Infinity`` literal so parsing can go on."""

    def __init__(self, literal: str) -> None:
        self.literal = literal


class _LongNumber:
    """Stands in for a number literal of more than MAX_NUMBER_TEXT characters (never converted:
    Python's ``int()`` of a long string is slow and refused past 4,300 digits)."""

    def __init__(self, text: str) -> None:
        self.literal = f"a number written with {len(text)} characters"


def _parse_int(text: str) -> int | _LongNumber:
    return _LongNumber(text) if len(text) > numbers.MAX_NUMBER_TEXT else int(text)


def _parse_float(text: str) -> float | _LongNumber:
    return _LongNumber(text) if len(text) > numbers.MAX_NUMBER_TEXT else float(text)


class _Obj(dict):
    """A parsed JSON object that remembers its duplicate keys."""

    dups: list[str]


def _pairs_hook(pairs: list[tuple[str, Any]]) -> _Obj:
    obj = _Obj()
    obj.dups = []
    for k, v in pairs:
        if k in obj:
            obj.dups.append(k)
        obj[k] = v
    return obj



def parse_json_strict(data: bytes, name: str, probs: Problems) -> tuple[bool, Any]:
    """Parse ``data`` as UTF-8 JSON, adding problems for invalid JSON, duplicate keys and
    non-finite numbers. Returns ``(ok, obj)``; ``obj`` has NaN in place of bad numbers."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        probs.add(name, f"not UTF-8 text ({exc})", f"save {name} as UTF-8 JSON")
        return False, None
    too_deep = depth_problem(text)
    if too_deep is not None:  # checked on the text: parsing it could exhaust the stack or the time
        probs.add(name, too_deep, f"flatten {name}: no legitimate entry nests more than a few levels or "
                  "holds that many keys")
        return False, None
    # The cyclic garbage collector is paused while the tree is built: tens of thousands of
    # new containers (a file of 87,000 empty objects) otherwise trigger full collections
    # over the growing tree again and again; JSON builds no cycles, so nothing is lost.
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        return _parse(text, name, probs)
    finally:
        if was_enabled:
            gc.enable()


def unsafe_char(s: str) -> str | None:
    """The first character of ``s`` that a reader of the board would not see as written:
    a control character (tab and newline excepted), an invisible format character (zero-width
    space U+200B, joiners, the byte-order mark U+FEFF), a bidirectional control (U+202A-202E,
    U+2066-2069, which reorder the text shown after them), a line or paragraph separator, a
    space other than U+0020, a private-use or unassigned code point. None when there is none.

    One pass in C (``str.isprintable``) for the usual clean text, a scan only when it fails:
    linear in the text's length either way.
    """
    if s.isprintable():
        return None
    for ch in s:
        if ch not in "\t\n" and not ch.isprintable():
            return ch
    return None


def _char_problem(ch: str) -> str:
    import unicodedata

    return (f"text holds U+{ord(ch):04X} ({unicodedata.name(ch, unicodedata.category(ch))}), an invisible or "
            "control character: the board's Markdown, HTML and CSV would show something other than "
            "what it says")


def _parse(text: str, name: str, probs: Problems) -> tuple[bool, Any]:
    try:
        obj = json.loads(text, object_pairs_hook=_pairs_hook, parse_constant=_NonFinite,
                         parse_int=_parse_int, parse_float=_parse_float)
    except (json.JSONDecodeError, ValueError, RecursionError) as exc:
        probs.add(name, f"not valid JSON ({exc})", f"fix the JSON syntax of {name} (check it with "
                  "'python -m json.tool')")
        return False, None
    count = [0]

    def number_problem(where: str, what: str) -> None:
        count[0] += 1
        if count[0] <= MAX_LISTED_NUMBER_PROBLEMS:
            probs.add(where, what, "write finite numbers of ordinary size only; NaN, Infinity and magnitudes "
                                   "beyond 1e300 are no result (a diverged run must be fixed, not submitted)")

    def at(path: tuple) -> str:
        # Paths are rendered only for a problem: building the text of every key's path cost
        # more than the rest of the walk (87,000 empty objects: 0.7 s of a 2 s check).
        where = "$"
        for step in path:
            where = _child(where, step)
        return where

    def text_problem(where: str, ch: str) -> None:
        text_count[0] += 1
        if text_count[0] <= MAX_LISTED_NUMBER_PROBLEMS:
            probs.add(where, _char_problem(ch), "remove it: names and texts are visible characters "
                      "only (plain spaces, letters, digits, punctuation)")

    def clean(x: Any, path: tuple) -> Any:
        t = type(x)  # exact types: json builds only these, and type() is cheaper than isinstance
        if t is str:
            ch = unsafe_char(x)
            if ch is not None:
                text_problem(at(path), ch)
            return x
        if t is _Obj:
            for k in x:
                ch = unsafe_char(k)
                if ch is not None:
                    text_problem(at(path) + " (a key)", ch)
            for k in x.dups:
                dup_count[0] += 1
                if dup_count[0] <= MAX_LISTED_NUMBER_PROBLEMS:
                    probs.add(at((*path, k[:80])),
                              f"duplicate key {k[:80]!r} (JSON readers disagree on which value wins)",
                              "keep exactly one entry for this key")
            return {k: clean(v, (*path, k)) for k, v in x.items()}
        if t is list:
            return [clean(v, (*path, i)) for i, v in enumerate(x)]
        if t is float or t is int:
            why = numbers.problem(x)
            if why is None:
                return x
            if t is float and not math.isfinite(x):
                number_problem(at(path), f"number {x} is not finite (it overflows a double)")
            else:
                number_problem(at(path), f"number {why}")
            return math.nan
        if t is _NonFinite:
            number_problem(at(path), f"non-finite number literal {x.literal}")
            return math.nan
        if t is _LongNumber:
            number_problem(at(path), f"{x.literal} is too long (at most {numbers.MAX_NUMBER_TEXT}): no "
                           "result needs that many digits")
            return math.nan
        return x

    dup_count = [0]
    text_count = [0]
    obj = clean(obj, ())
    if text_count[0] > MAX_LISTED_NUMBER_PROBLEMS:
        probs.add("$", f"... and {text_count[0] - MAX_LISTED_NUMBER_PROBLEMS} more texts with invisible or "
                  "control characters (not listed)", "remove them")
    if dup_count[0] > MAX_LISTED_NUMBER_PROBLEMS:
        probs.add("$", f"... and {dup_count[0] - MAX_LISTED_NUMBER_PROBLEMS} more duplicate keys "
                  "(not listed)",
                  "keep exactly one entry for every key")
    if count[0] > MAX_LISTED_NUMBER_PROBLEMS:
        probs.add("$", f"... and {count[0] - MAX_LISTED_NUMBER_PROBLEMS} more numbers that are not finite "
                  "or too large (not listed)",
                  "write finite numbers only")
    return True, obj


def parse_json_bytes(data: bytes, where: str) -> Any:
    """:func:`parse_json_strict`, refusing the file at its first problem: ``ValueError`` naming ``where``.

    What ``build`` reads a submission with (validated folders parse without a problem).
    """
    probs = Problems()
    ok, obj = parse_json_strict(data, where, probs)
    if probs or not ok:
        first = probs[0].problem if probs else "unreadable"
        at = f" at {probs[0].where}" if probs and probs[0].where not in (where, "$") else ""
        more = f" and {len(probs) - 1 + probs.dropped} more problem(s)" if len(probs) > 1 else ""
        raise ValueError(f"{where} is not valid JSON ({first}{at}{more}); fix the file (check it with "
                         "'swarm-bench leaderboard validate')")
    return obj
