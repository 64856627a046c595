"""The numeric gate: every number that comes from outside swarm-bench passes through here.

Outside numbers are the ones a person or another program wrote: JSON submissions and
verification records, board and task TOML files, experiment files, ``key=value``
overrides, a run's ``config.json``. Python reads a JSON or TOML integer of any size
(``10**400`` is a valid JSON number) and ``float("1e400")`` is ``inf``, so without a gate
such a number travels on until ``float()``, ``math.isfinite`` or NumPy raises
``OverflowError`` (not a ``ValueError``: the handlers let it escape as a traceback) or
silently turns into ``inf``.

The gate's rule, one for every entry point: a number is accepted when it is

- a real number, not a boolean (``true`` is not ``1`` here);
- finite: no NaN, no infinity, whether written as a literal, as a string (``"inf"``,
  ``"nan"``) or as a float that overflowed (``1e400``);
- of magnitude at most :data:`MAX_MAGNITUDE` (integers are compared exactly, never
  converted first, so a 10,000-digit integer costs no more than a short one);
- inside the caller's range, when one is given.

Anything else is a :class:`NumberError` (a ``ValueError``) whose message is one line
naming the field and never echoing more than :data:`MAX_SHOWN` characters of the value.

Callers: :mod:`swarm_bench.core.config` (overrides, task files through the registry,
experiment files, ``config.json``), :mod:`swarm_bench.leaderboard.jsonparse` (every number
of a submission or verification record), :mod:`swarm_bench.leaderboard.board` (board
files), :mod:`swarm_bench.leaderboard.scoring` (what ``build`` scores) and
:mod:`swarm_bench.experiments.spec`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

#: Largest magnitude accepted: far beyond any return, step count or hyper-parameter, and far
#: enough below the largest double (1.8e308) that sums and products of a few of them stay finite.
MAX_MAGNITUDE = 1e300
#: Most characters of a refused value quoted in a message.
MAX_SHOWN = 80
#: Longest numeric string parsed (a longer one is refused before parsing: Python's ``int()``
#: of a long string is quadratic, and no legitimate number needs more digits).
MAX_NUMBER_TEXT = 1000


class NumberError(ValueError):
    """An outside number the gate refuses; ``field`` names it, ``reason`` says why."""

    def __init__(self, field: str, reason: str, syntax: bool = False) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason
        #: True when the text does not spell a number at all (a type error rather than a range one).
        self.syntax = syntax


def shown(value: Any, limit: int = MAX_SHOWN) -> str:
    """``repr`` of ``value`` for a message, at most ``limit`` characters (long integers by size)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        # str() of a huge int is itself slow (and refused past 4,300 digits): describe it.
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 15] + f"... ({len(text)} chars)"


def problem(value: Any) -> str | None:
    """Why ``value`` is not an acceptable number (see the module doc), or None when it is.

    Booleans and non-numbers are refused; strings are not parsed here (:func:`parse`).
    """
    if isinstance(value, bool):
        return f"{value!r} is a boolean, not a number"
    if isinstance(value, int):
        if abs(value) > MAX_MAGNITUDE:  # exact int/float comparison: no conversion, no overflow
            return f"{shown(value)} is too large (at most {MAX_MAGNITUDE:g} in magnitude)"
        return None
    if isinstance(value, float):
        if not math.isfinite(value):
            return f"{value!r} must be finite (NaN and infinity are not allowed)"
        if abs(value) > MAX_MAGNITUDE:
            return f"{value!r} is too large (at most {MAX_MAGNITUDE:g} in magnitude)"
        return None
    return f"{shown(value)} is {type(value).__name__}, not a number"


def check(value: Any, field: str, *, lo: float | None = None, hi: float | None = None,
          integer: bool = False) -> int | float:
    """``value`` itself when it passes the gate (and ``lo <= value <= hi``), else :class:`NumberError`.

    ``integer=True`` also refuses non-integers (a float with a fraction; a whole float such
    as ``3.0`` is returned as the int ``3``).
    """
    why = problem(value)
    if why is not None:
        raise NumberError(field, why)
    if integer and isinstance(value, float):
        if not value.is_integer():
            raise NumberError(field, f"{value!r} is not a whole number")
        value = int(value)
    if lo is not None and value < lo:
        raise NumberError(field, f"{shown(value)} is below the lowest allowed value {lo}")
    if hi is not None and value > hi:
        raise NumberError(field, f"{shown(value)} is above the highest allowed value {hi}")
    return value


def parse(text: str, field: str, *, integer: bool = False) -> int | float:
    """A number typed as text (``"3"``, ``"3e-4"``, ``"0x10"`` is refused) through the gate.

    ``integer=True`` reads an integer (``"3.0"`` is refused: an integer field wants digits).
    Strings longer than :data:`MAX_NUMBER_TEXT` characters are refused before parsing.
    """
    if not isinstance(text, str):
        return check(text, field, integer=integer)
    t = text.strip()
    if len(t) > MAX_NUMBER_TEXT:
        raise NumberError(field, f"a number written with {len(t)} characters is too long "
                          f"(at most {MAX_NUMBER_TEXT})")
    try:
        value: int | float = int(t) if integer else float(t)
    except ValueError:
        want = "an integer" if integer else "a number"
        raise NumberError(field, f"{shown(text)} is not {want}", syntax=True) from None
    return check(value, field, integer=integer)


def as_float(value: Any, field: str, **bounds: float) -> float:
    """:func:`parse` (a string) or :func:`check` (a number), then ``float``: never ``OverflowError``."""
    v = parse(value, field) if isinstance(value, str) else value
    return float(check(v, field, **bounds))


def bad_numbers(obj: Any, where: str = "$") -> Iterator[tuple[str, str]]:
    """``(path, reason)`` for every number in parsed JSON/TOML ``obj`` that fails the gate.

    Walks dicts and lists (paths like ``$.a[2]``); booleans and strings are not numbers and
    are skipped (their types are the schema's concern). Iterative, so any depth is safe.
    """
    stack: list[tuple[str, Any]] = [(where, obj)]
    while stack:
        path, x = stack.pop()
        if isinstance(x, dict):
            stack.extend((f"{path}.{k}", v) for k, v in reversed(list(x.items())))
        elif isinstance(x, list):
            stack.extend((f"{path}[{i}]", v) for i, v in reversed(list(enumerate(x))))
        elif isinstance(x, int | float) and not isinstance(x, bool):
            why = problem(x)
            if why is not None:
                yield path, why
