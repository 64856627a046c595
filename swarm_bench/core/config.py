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
    """Convert ``value`` to the field's type; strings (from the CLI) are parsed."""
    typ = f.type if isinstance(f.type, str) else f.type.__name__
    bad = ValueError(
        f"{owner}: {f.name}={value!r} has the wrong type; expected {describe_field(f)}"
    )
    if typ == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in _BOOL_STRINGS:
            return _BOOL_STRINGS[value.lower()]
        raise bad
    if typ == "int":
        if isinstance(value, bool):
            raise bad
        if isinstance(value, int):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                raise bad from None
        raise bad
    if typ == "float":
        if isinstance(value, bool):
            raise bad
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                raise bad from None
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
        raise ValueError(f"{owner}: {f.name}={value!r} is not allowed; expected {describe_field(f)}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{owner}: {f.name}={value!r} must be finite; expected {describe_field(f)}")
        if (m.get("lo") is not None and value < m["lo"]) or (m.get("hi") is not None and value > m["hi"]):
            raise ValueError(f"{owner}: {f.name}={value!r} is out of range; expected {describe_field(f)}")


def apply_overrides(cfg: C, overrides: dict[str, Any], owner: str = "config") -> C:
    """Return a copy of the frozen dataclass ``cfg`` with validated ``overrides``.

    ``owner`` (task id or algorithm name) prefixes error messages. Runs ``cfg.check()``
    on the result when the config defines it.
    """
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    clean = {}
    for key, value in overrides.items():
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ValueError(
                f"{owner}: unknown key {key!r}.{hint} Valid keys:\n{valid_keys_message(cfg)}"
            )
        v = _coerce(fields[key], value, owner)
        _check_range(fields[key], v, owner)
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
