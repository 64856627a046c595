"""The schema check of a submission: ``jsonschema`` (draft 2020-12), each error worded as a problem.

:func:`check_schema` runs the validator of :func:`_validator_class` (four keywords read
strictly, see there) over a parsed ``submission.json`` against :mod:`.schema`'s schema and
adds one :class:`~.problems.Problem` per error, at its JSON path, with a fix taken from the
schema node's ``description``. The errors are drawn lazily and capped
(:data:`MAX_SCHEMA_ERRORS` drawn, :data:`MAX_LISTED_SCHEMA_PROBLEMS` listed), so a file that
is wrong everywhere costs no more time than one of that many defects.
"""

from __future__ import annotations

import itertools
import json
import re
from typing import Any

from swarm_bench.leaderboard.problems import Problems
from swarm_bench.leaderboard.problems import child as _child

#: Schema problems listed per file; the checker stops after MAX_SCHEMA_ERRORS raw errors, so a
#: file that is wrong everywhere costs no more time than one of that many defects.
MAX_LISTED_SCHEMA_PROBLEMS = 200
MAX_SCHEMA_ERRORS = 2000


_JSON_TYPES = {"object": "a JSON object", "array": "a JSON array", "string": "a JSON string",
               "integer": "a JSON integer", "number": "a JSON number", "boolean": "true or false",
               "null": "null"}


def _type_ok(x: Any, t: str) -> bool:
    if t == "object":
        return isinstance(x, dict)
    if t == "array":
        return isinstance(x, list)
    if t == "string":
        return isinstance(x, str)
    if t == "boolean":
        return isinstance(x, bool)
    if t == "integer":
        return isinstance(x, int) and not isinstance(x, bool)
    if t == "number":
        return isinstance(x, int | float) and not isinstance(x, bool)
    if t == "null":
        return x is None
    raise ValueError(f"schema type {t!r} not supported")


def _kind(x: Any) -> str:
    for t in ("boolean", "integer", "number", "string", "array", "object", "null"):
        if _type_ok(x, t):
            return "a fractional number" if t == "number" else _JSON_TYPES[t]
    return type(x).__name__


_VALIDATOR_CLASS: Any = None


def _validator_class() -> Any:
    """Draft 2020-12 of ``jsonschema``, with four keywords read as this board's files mean them.

    - ``integer`` is a JSON integer only: jsonschema also counts ``300000.0``, which the
      schema's readers (``json`` gives a float) do not;
    - ``const`` compares types too (``1.0`` is not the format version ``1``);
    - ``pattern`` matches the whole string (ECMA-262's ``$``; Python's also matches before
      a final newline, which would let ``"slug\n"`` through);
    - ``required``, ``propertyNames`` and ``additionalProperties: false`` report each key
      as its own error at the key's path (one problem, one fix, each), in file order.
    """
    global _VALIDATOR_CLASS
    if _VALIDATOR_CLASS is not None:
        return _VALIDATOR_CLASS
    from jsonschema import Draft202012Validator, ValidationError, validators

    def const(validator, c, instance, schema):
        if type(instance) is not type(c) or instance != c:
            yield ValidationError(f"{instance!r} is not {c!r}")

    def pattern(validator, pat, instance, schema):
        if validator.is_type(instance, "string") and not re.fullmatch(pat, instance):
            yield ValidationError(f"{instance!r} does not match {pat!r}")

    def required(validator, keys, instance, schema):
        if validator.is_type(instance, "object"):
            for k in keys:
                if k not in instance:
                    yield ValidationError(f"{k!r} is a required property", path=[k])

    def property_names(validator, names, instance, schema):
        if validator.is_type(instance, "object"):
            for k in instance:
                if any(True for _ in validator.descend(instance=k, schema=names)):
                    yield ValidationError(f"key {k!r} is not a valid name", path=[k])

    def additional_properties(validator, extra, instance, schema):
        if not validator.is_type(instance, "object"):
            return
        props = schema.get("properties", {})
        for k in instance:
            if k in props:
                continue
            if validator.is_type(extra, "object"):
                yield from validator.descend(instance[k], extra, path=k)
            elif extra is False:
                yield ValidationError(f"unknown key {k!r}", path=[k])

    default_items = Draft202012Validator.VALIDATORS["items"]

    def items(validator, sub, instance, schema):
        # The returns lists are the bulk of a submission (up to a million numbers): checked
        # here in one pass, jsonschema's per-item descent cost ~5 us a number.
        if sub == {"type": "number"} and validator.is_type(instance, "array"):
            for i, x in enumerate(instance):
                if isinstance(x, bool) or not isinstance(x, int | float):
                    yield from validator.descend(x, sub, path=i)
            return
        yield from default_items(validator, sub, instance, schema)

    strict_integer = Draft202012Validator.TYPE_CHECKER.redefine(
        "integer", lambda checker, x: isinstance(x, int) and not isinstance(x, bool))
    _VALIDATOR_CLASS = validators.extend(
        Draft202012Validator,
        {"const": const, "pattern": pattern, "required": required, "propertyNames": property_names,
         "additionalProperties": additional_properties, "items": items},
        type_checker=strict_integer)
    return _VALIDATOR_CLASS


#: What is wrong with a value failing a keyword: templates over ``x`` (the value), ``v`` (the
#: keyword's value), ``xj``/``vj`` (their JSON), ``n`` (the value's length) and ``kind``/``want``
#: (its JSON type and the one expected).
_PROBLEM = {
    "const": "is {xj}, must be {vj}",
    "type": "is {kind}, expected {want}",
    "minLength": "is shorter than {v} character(s)",
    "maxLength": "is {n} characters long, at most {v} allowed",
    "pattern": "{xj:.200} does not match {v}",
    "minimum": "is {x}, must be >= {v}",
    "maximum": "is {x}, must be <= {v}",
    "minItems": "has {n} item(s), at least {v} needed",
    "maxItems": "has {n} items, at most {v} allowed",
    "minProperties": "has {n} entries, at least {v} needed",
}
#: The fix, where it is not "fix it"; the schema node's description follows it.
_FIX = {"const": "set it to {vj}", "type": "write {want}", "minLength": "fill it in",
        "maxLength": "shorten it", "minProperties": "fill it in"}


def _problem(err: Any, where: str) -> tuple[str, str, str] | None:
    """``(where, problem, fix)`` of one jsonschema error (None for a keyword the schema does not use)."""
    x, sch, v, kw = err.instance, err.schema, err.validator_value, err.validator
    doc = sch.get("description", "") if isinstance(sch, dict) else ""
    hint = f" ({doc})" if doc else ""
    if kw in _PROBLEM:
        xj = json.dumps(x)
        fields = {"x": x, "v": v, "xj": xj if len(xj) <= 200 else xj[:200] + "...", "vj": json.dumps(v),
                  "kind": _kind(x),
                  "n": len(x) if isinstance(x, str | list | dict) else 0,
                  "want": _JSON_TYPES.get(v, v) if isinstance(v, str) else v}
        fix = _FIX.get(kw, "fix it").format(**fields)
        return where, _PROBLEM[kw].format(**fields), fix + hint
    # The per-key keywords: the error's path ends in the key (see _validator_class).
    key = err.path[-1] if err.path else None
    props = sch.get("properties", {})
    if kw == "required":
        sub = props.get(key, {}).get("description", "")
        return where, "required key is missing", f"add {key!r}" + (f" ({sub})" if sub else "")
    if kw == "propertyNames":
        return where, f"key {key!r} does not match {v.get('pattern')}", f"rename or remove it{hint}"
    if kw == "additionalProperties":
        return where, f"unknown key {key!r}", f"remove it; allowed keys here: {', '.join(props) or 'none'}"
    return None


def check_schema(x: Any, sch: dict[str, Any], where: str, probs: Problems,
                 root: dict[str, Any] | None = None) -> None:
    """Check ``x`` against the JSON Schema ``sch`` (draft 2020-12, :mod:`.schema`), adding problems.

    The validation is ``jsonschema``'s (see :func:`_validator_class` for the four keywords
    read strictly); this function words each error as a problem at its JSON path under
    ``where`` with a fix, using the ``description`` of the schema node as the hint. The
    value under a key whose name is invalid is not checked further (the key is the
    problem). ``root`` is accepted for compatibility and ignored: ``$ref`` resolves
    against ``sch``.
    """
    # The errors come lazily: a file with a defect at every value stops costing time once
    # MAX_SCHEMA_ERRORS are in (the rest is summarised in one line).
    errors = list(itertools.islice(_validator_class()(sch).iter_errors(x), MAX_SCHEMA_ERRORS + 1))
    more = len(errors) > MAX_SCHEMA_ERRORS
    errors = errors[:MAX_SCHEMA_ERRORS]
    bad_names = {tuple(e.absolute_path) for e in errors if e.validator == "propertyNames"}
    # A value of the wrong type (or not the constant) is one problem: the node's other
    # keywords (a minimum on a fractional "integer") would only repeat it.
    wrong = {(tuple(e.absolute_path), id(e.schema)) for e in errors if e.validator in ("type", "const")}
    listed = 0
    for err in errors:
        path = tuple(err.absolute_path)
        # Prefixes by set lookup (paths are at most MAX_JSON_DEPTH long): comparing every
        # error with every bad name was quadratic.
        if err.validator != "propertyNames" and any(path[:i] in bad_names for i in range(len(path) + 1)):
            continue
        if err.validator not in ("type", "const") and (path, id(err.schema)) in wrong:
            continue
        at = where
        for step in path:
            at = _child(at, step)
        row = _problem(err, at)
        if row is None:
            raise ValueError(f"schema keyword {err.validator!r} has no problem wording; add it to _problem")
        if listed == MAX_LISTED_SCHEMA_PROBLEMS:
            more = True
            break
        probs.add(*row)
        listed += 1
    if more:
        probs.add(where, f"more structure problems than the {listed} listed (checking stopped there)",
                  "fix the problems listed, then validate again; a file written by 'swarm-bench leaderboard "
                  "submit' has none")

