"""Typed, frozen, validated configs for tasks and algorithms.

A config is a frozen dataclass whose fields are declared with :func:`param`, which
records the allowed range or choices and a one-line doc. :func:`apply_overrides`
returns a new config with overrides applied, rejecting (with a ``ValueError`` that
names the key and lists the valid keys/ranges) unknown keys, wrong types and values
out of range. Cross-field rules (e.g. more mice than cells) live in a config's
``check()`` method, which raises ``ValueError`` naming the offending keys.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any, TypeVar

from swarm_bench.core import numbers

C = TypeVar("C")

_BOOL_STRINGS = {"true": True, "1": True, "yes": True, "false": False, "0": False, "no": False}


def param(default: Any, *, lo: float | None = None, hi: float | None = None,
          choices: tuple | None = None, doc: str = "", allow: tuple = (), added: bool = False) -> Any:
    """Declare a config field with its default, closed range ``[lo, hi]`` or choices.

    ``allow`` lists extra special values accepted outside the range (e.g. ``(-1,)``
    for "communication off"). ``added`` marks a field added to an existing task version
    whose default reproduces that version exactly: it is left out of the task's config
    hash while at its default, so hashes pinned before it existed (leaderboard entries,
    run directories) stay valid.
    """
    meta = {"lo": lo, "hi": hi, "choices": choices, "doc": doc, "allow": allow, "added": added}
    return dataclasses.field(default=default, metadata=meta)


def describe_field(f: dataclasses.Field, default: Any = dataclasses.MISSING) -> str:
    """Human-readable ``name: type in range (default ...)`` line for error messages and docs.

    ``default`` overrides the field's class default in the text (an algorithm's or task
    file's own default, which is what an override replaces).
    """
    m = f.metadata
    typ = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    rng = ""
    if m.get("choices"):
        rng = " one of " + ", ".join(repr(c) for c in m["choices"])
    elif m.get("lo") is not None or m.get("hi") is not None:
        lo = "-inf" if m.get("lo") is None else m["lo"]
        hi = "inf" if m.get("hi") is None else m["hi"]
        rng = f" in [{lo}, {hi}]"
        if m.get("allow"):
            rng += " or " + ", ".join(repr(a) for a in m["allow"])
    shown = f.default if default is dataclasses.MISSING else default
    return f"{f.name}: {typ}{rng} (default {shown!r})"


def valid_keys_message(cfg: Any) -> str:
    """All fields of the config class ``cfg`` with types and ranges, one per line.

    Given a config *instance*, its values are shown as the defaults: the defaults an
    override really replaces (IPPO's ``lr`` 5e-4 from its TOML, not the class's 3e-4).
    """
    if isinstance(cfg, type):
        return "\n".join("  " + describe_field(f) for f in dataclasses.fields(cfg))
    return "\n".join("  " + describe_field(f, getattr(cfg, f.name)) for f in dataclasses.fields(cfg))


def _coerce(f: dataclasses.Field, value: Any, owner: str) -> Any:
    """Convert ``value`` to the field's type; strings (from the CLI) are parsed.

    Numbers go through the numeric gate (:mod:`swarm_bench.core.numbers`): booleans, NaN,
    infinities and magnitudes beyond what a double holds (``10**400`` from JSON or TOML,
    ``"1e400"`` from the command line) are a one-line ``ValueError`` naming the field,
    never an ``OverflowError``.
    """
    typ = f.type if isinstance(f.type, str) else f.type.__name__
    bad = ValueError(
        f"{owner}: {f.name}={numbers.shown(value)} has the wrong type; expected {describe_field(f)}"
    )
    if typ in ("int", "float"):
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise bad
        try:
            if typ == "int":
                if isinstance(value, float) and not value.is_integer():
                    raise bad
                v = numbers.parse(value, f.name, integer=True)
                # Integer fields reach JAX and NumPy as int64: a larger one overflows there.
                return numbers.check(v, f.name, lo=-(2 ** 63), hi=2 ** 63 - 1)
            return numbers.as_float(value, f.name)
        except numbers.NumberError as exc:
            if exc.syntax:
                raise bad from None
            raise ValueError(f"{owner}: {f.name}: {exc.reason}; expected {describe_field(f)}") from None
    if typ == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _BOOL_STRINGS:
            return _BOOL_STRINGS[value.lower()]
        raise bad
    if typ == "str":
        if isinstance(value, str):
            return value
        raise bad
    return value


def _check_range(f: dataclasses.Field, value: Any, owner: str) -> None:
    m = f.metadata
    if value in m.get("allow", ()):
        return
    if m.get("choices") is not None and value not in m["choices"]:
        raise ValueError(f"{owner}: {f.name}={numbers.shown(value)} is not allowed; "
                         f"expected {describe_field(f)}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{owner}: {f.name}={value!r} must be finite; expected {describe_field(f)}")
        if (m.get("lo") is not None and value < m["lo"]) or (m.get("hi") is not None and value > m["hi"]):
            raise ValueError(f"{owner}: {f.name}={numbers.shown(value)} is out of range; "
                             f"expected {describe_field(f)}")


def did_you_mean(word: str, choices: Any) -> str:
    """`` Did you mean 'x'?`` for the choice closest to a mistyped ``word`` (difflib), or ``""``.

    The one suggestion mechanism of every "unknown ..." message: config keys, train's
    overrides, task ids.
    """
    close = difflib.get_close_matches(str(word)[:200], [str(c) for c in choices], n=1)
    return f" Did you mean {close[0]!r}?" if close else ""


def _with_default(f: dataclasses.Field, default: Any) -> dataclasses.Field:
    """A copy of ``f`` whose default (as error messages show it) is ``default``."""
    import copy

    g = copy.copy(f)
    g.default = default
    return g


def apply_overrides(cfg: C, overrides: dict[str, Any], owner: str = "config") -> C:
    """Return a copy of the frozen dataclass ``cfg`` with validated ``overrides``.

    ``owner`` (task id or algorithm name) prefixes error messages. Runs ``cfg.check()``
    on the result when the config defines it.
    """
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    clean = {}
    for key, value in overrides.items():
        if key not in fields:
            raise ValueError(
                f"{owner}: unknown key {key!r}.{did_you_mean(key, fields)} Valid keys:\n"
                f"{valid_keys_message(cfg)}"
            )
        # Errors quote the default the override replaces (IPPO's lr 5e-4 from its TOML), not the class's.
        field = _with_default(fields[key], getattr(cfg, key))
        v = _coerce(field, value, owner)
        _check_range(field, v, owner)
        clean[key] = v
    new = dataclasses.replace(cfg, **clean)
    for f in dataclasses.fields(new):
        _check_range(f, getattr(new, f.name), owner)
    if hasattr(new, "check"):
        new.check()
    return new


def parse_cli_overrides(items: list[str]) -> dict[str, str]:
    """Turn ``["n_cats=3", "lr=3e-4"]`` into ``{"n_cats": "3", "lr": "3e-4"}``.

    Values stay strings; :func:`apply_overrides` parses them by field type.
    """
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"override {item!r} is not of the form key=value (e.g. n_cats=3)")
        k, v = item.split("=", 1)
        if not k:
            raise ValueError(f"override {item!r} has an empty key")
        out[k.strip()] = v.strip()
    return out


def to_dict(cfg: Any) -> dict[str, Any]:
    """Plain dict of a config dataclass (JSON-serialisable for our field types)."""
    return dataclasses.asdict(cfg)
