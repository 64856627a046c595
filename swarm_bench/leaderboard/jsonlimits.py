"""Bounds on untrusted JSON before it is parsed: nesting depth and key count (sizes: the callers).

Python's ``json`` module and every recursive walk over its result (schema checks,
cleaning, scoring) recurse once per nesting level, so a file nested a few hundred levels
deep raises ``RecursionError`` somewhere far from the file that caused it. Measuring
the depth on the text first turns that into an ordinary problem of that one file.

The measurement is linear in the text's length whatever the text holds: the string
literals are removed by one possessive regular expression that can never backtrack
(an unterminated string runs to the end of the text, as a parser reads it, instead of
being retried from every later quote, which made the earlier version quadratic: 64 KB
of ``\\"`` pairs took 29 s), and the brackets that remain are counted with NumPy.
"""

from __future__ import annotations

import re

import numpy as np

#: Deepest nesting of objects/arrays accepted in submission and verification files. The
#: deepest legitimate path, ``$.hyperparameters.<task>.task_overrides.<task>.<key>``, is 5.
MAX_JSON_DEPTH = 32

# A JSON string literal (escapes included): its brackets are text, not nesting. The body
# is possessive (``*+``: never given back), and a literal ends at its closing quote, at the
# end of the text, or at a lone backslash ending the text, so every match succeeds where it
# starts and each character is read once.
_STRING = re.compile(r'"(?:[^"\\]|\\.)*+(?:"|\\?\Z)', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
_NOT_COLON = re.compile(r"[^:]+")

#: Most object keys accepted in one file (colons outside strings). A submission holds about
#: four per task and seed (3 tasks x 100 seeds: 1,200); the schema check walks every key at
#: ~25 us each, so this bounds its time whatever the file's size.
MAX_JSON_KEYS = 20_000


def _without_strings(text: str) -> str:
    return _STRING.sub("", text)


def nesting_depth(text: str) -> int:
    """Deepest object/array nesting of JSON ``text`` (0 for a scalar), counted without parsing.

    Brackets inside string literals are ignored (an unterminated literal runs to the end
    of the text). On malformed text the count is still a bound of what a parser would
    recurse into. Time and memory are linear in ``len(text)``.
    """
    return _depth(_without_strings(text))


def _depth(bare: str) -> int:
    brackets = _NOT_BRACKET.sub("", bare)
    if not brackets:
        return 0
    codes = np.frombuffer(brackets.encode("ascii"), dtype=np.uint8)
    steps = np.where((codes == ord("[")) | (codes == ord("{")), 1, -1).astype(np.int64)
    return max(0, int(np.cumsum(steps).max()))


def depth_problem(text: str, limit: int = MAX_JSON_DEPTH, max_keys: int = MAX_JSON_KEYS) -> str | None:
    """A one-line problem when ``text`` nests deeper than ``limit`` or holds more than
    ``max_keys`` object keys, else None (linear time, nothing parsed)."""
    bare = _without_strings(text)
    d = _depth(bare)
    if d > limit:
        return f"JSON nested {d} levels deep, more than the limit {limit}"
    keys = len(_NOT_COLON.sub("", bare))
    if keys > max_keys:
        return f"JSON holds {keys} object keys, more than the limit {max_keys}"
    return None
