"""Bounds on untrusted JSON before it is parsed: nesting depth (sizes are checked by the callers).

Python's ``json`` module and every recursive walk over its result (schema checks,
cleaning, scoring) recurse once per nesting level, so a file nested a few hundred levels
deep raises ``RecursionError`` somewhere far from the file that caused it. Measuring
the depth on the text first turns that into an ordinary problem of that one file.
"""

from __future__ import annotations

import re

#: Deepest nesting of objects/arrays accepted in submission and verification files. The
#: deepest legitimate path, ``$.hyperparameters.<task>.task_overrides.<task>.<key>``, is 5.
MAX_JSON_DEPTH = 32

# A JSON string literal (escapes included): its brackets are text, not nesting.
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = re.compile(r"[\[\]{}]")


def nesting_depth(text: str) -> int:
    """Deepest object/array nesting of JSON ``text`` (0 for a scalar), counted without parsing.

    Brackets inside string literals are ignored. On malformed text the count is still a
    bound of what a parser would recurse into.
    """
    depth = best = 0
    for m in _BRACKETS.finditer(_STRING.sub("", text)):
        if m.group() in "[{":
            depth += 1
            best = max(best, depth)
        else:
            depth -= 1
    return best


def depth_problem(text: str, limit: int = MAX_JSON_DEPTH) -> str | None:
    """A one-line problem when ``text`` nests deeper than ``limit``, else None."""
    d = nesting_depth(text)
    if d > limit:
        return f"JSON nested {d} levels deep, more than the limit {limit}"
    return None
