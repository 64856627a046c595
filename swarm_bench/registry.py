"""Task registry: versioned, declarative task configs read from ``tasks/*.toml``.

Each TOML file declares one task variant::

    id = "catmouse-grid"          # family name, without version
    version = 0                   # the task id is "catmouse-grid-v0"
    entry_point = "swarm_bench.envs.grid.catmouse:CatMouseGrid"
    description = "..."
    [params]                      # overrides of the env class's default_config()
    grid_size = 4

``make("catmouse-grid")`` resolves to the latest version; ``make("catmouse-grid-v0")``
pins one. A file with ``preview = true`` registers a version that the family name does not
resolve to until it is promoted (it meets its acceptance floors): it is reachable only by its
versioned id. The :func:`config_hash` of the resolved parameters (stable over key order)
identifies exactly which variant a result came from.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import re
import tomllib
import warnings
from functools import lru_cache
from typing import Any

from swarm_bench.core.config import apply_overrides, did_you_mean
from swarm_bench.resources import tasks_dir

_ID_RE = re.compile(r"^(?P<name>[a-z0-9][a-z0-9-]*?)(?:-v(?P<version>\d+))?$")


@dataclasses.dataclass(frozen=True)
class TaskSpec:
    """One registered task version as declared in its TOML file."""

    name: str
    version: int
    entry_point: str
    description: str
    params: dict[str, Any]
    gym_id: str
    source: str
    #: Not (yet) the family's latest version: ``make(name)`` skips it.
    preview: bool = False
    #: ``{rule set: params}`` of the file's ``[rules.<name>]`` tables: what choosing
    #: ``rules="<name>"`` brings along (e.g. the paper-code rules' 50-step episodes), unless
    #: the caller sets those keys too (:func:`resolved_config`).
    rule_params: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)

    @property
    def task_id(self) -> str:
        """Versioned id, e.g. ``"catmouse-grid-v0"``."""
        return f"{self.name}-v{self.version}"

    def env_class(self) -> type:
        """Import and return the environment class named by ``entry_point``.

        ``ValueError`` naming the task file when the module or the class does not exist.
        """
        module, _, attr = self.entry_point.partition(":")
        try:
            cls = getattr(importlib.import_module(module), attr, None)
        except ModuleNotFoundError as exc:
            if not module.startswith(exc.name or "\0"):
                raise  # a dependency of the module is missing, not the module itself
            cls = None
        if not isinstance(cls, type):
            raise ValueError(f"task file {self.source}: entry_point {self.entry_point!r} names no class "
                             f"(module {module!r}, attribute {attr!r}); fix it to 'package.module:Class'")
        return cls


class TaskFileWarning(UserWarning):
    """A ``tasks/*.toml`` file that cannot be registered (the other tasks still are)."""


#: Keys a task file may hold, with what each must be.
_FILE_KEYS = {"id": "a task family name (lowercase words joined by hyphens)",
              "version": "a non-negative TOML integer (version = 1, not 1.0 or \"1\")",
              "entry_point": "'package.module:Class'", "description": "a non-empty string",
              "params": "a table of env parameters", "gym_id": "a string",
              "preview": "true or false", "rules": "a table of parameter tables, one per rule set"}
_REQUIRED_KEYS = ("id", "version", "entry_point", "description")
_NAME_RE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*$")
_ENTRY_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")


def _parse_task_file(path) -> TaskSpec:
    """One task file as a :class:`TaskSpec`; ``ValueError`` naming the file, the key and the fix."""
    name = path.name
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"task file {name} is not valid TOML ({exc}); fix its syntax") from None
    unknown = sorted(set(raw) - set(_FILE_KEYS))
    if unknown:
        raise ValueError(f"task file {name}: unknown key(s) {unknown}; valid keys: {sorted(_FILE_KEYS)}")
    missing = [k for k in _REQUIRED_KEYS if k not in raw]
    if missing:
        raise ValueError(f"task file {name} lacks key(s) {missing}; add them")

    def bad(key: str) -> ValueError:
        return ValueError(f"task file {name}: {key} = {raw[key]!r} is not {_FILE_KEYS[key]}")

    if not isinstance(raw["id"], str) or not _NAME_RE.match(raw["id"]) or re.search(r"-v\d+$", raw["id"]):
        raise bad("id")
    v = raw["version"]
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:  # 9.7 must never become v9
        raise bad("version")
    if not isinstance(raw["entry_point"], str) or not _ENTRY_RE.match(raw["entry_point"]):
        raise bad("entry_point")
    if not isinstance(raw["description"], str) or not raw["description"].strip():
        raise bad("description")
    for key, kind in (("params", dict), ("gym_id", str), ("preview", bool), ("rules", dict)):
        if key in raw and not isinstance(raw[key], kind):
            raise bad(key)
    presets = raw.get("rules", {})
    if not all(isinstance(t, dict) for t in presets.values()):
        raise bad("rules")
    return TaskSpec(name=raw["id"], version=v, entry_point=raw["entry_point"],
                    description=raw["description"].strip(), params=dict(raw.get("params", {})),
                    gym_id=raw.get("gym_id", ""), source=name, preview=bool(raw.get("preview", False)),
                    rule_params={k: dict(t) for k, t in presets.items()})


@lru_cache(maxsize=1)
def _load_specs() -> dict[str, TaskSpec]:
    """Every registrable task file, by task id. A file that cannot be registered (invalid
    TOML, keys, version; an id declared twice) is left out with a :class:`TaskFileWarning`
    and its problem kept in :data:`_BROKEN`, so the other tasks work and asking for the
    broken one names the file and the fix (:func:`resolve`)."""
    specs: dict[str, TaskSpec] = {}
    _BROKEN.clear()
    declared: dict[str, list[str]] = {}
    for path in sorted(tasks_dir().glob("*.toml")):
        try:
            spec = _parse_task_file(path)
        except ValueError as exc:
            _BROKEN[path.stem] = str(exc)
            warnings.warn(f"{exc} (the file is skipped; the other tasks are registered)", TaskFileWarning,
                          stacklevel=3)
            continue
        declared.setdefault(spec.task_id, []).append(path.name)
        specs[spec.task_id] = spec
    for tid, files in declared.items():
        if len(files) > 1:
            del specs[tid]
            msg = f"task {tid} is declared by {len(files)} task files ({', '.join(files)}); keep one"
            _BROKEN[tid] = msg
            warnings.warn(msg + " (both are skipped)", TaskFileWarning, stacklevel=3)
    return specs


#: ``{file stem or task id: problem}`` of the task files :func:`_load_specs` left out.
_BROKEN: dict[str, str] = {}


def _broken_for(task_id: str) -> str | None:
    """The problem of a left-out task file that ``task_id`` (versioned or family) names."""
    _load_specs()
    if task_id in _BROKEN:
        return _BROKEN[task_id]
    family = [msg for stem, msg in sorted(_BROKEN.items()) if re.sub(r"-v\d+$", "", stem) == task_id]
    return family[0] if family else None


def task_ids() -> list[str]:
    """All registered versioned task ids, sorted."""
    return sorted(_load_specs())


def resolve(task_id: str) -> TaskSpec:
    """Find the spec for ``"name-vN"`` or ``"name"`` (latest version not marked ``preview``).

    Raises ``ValueError`` listing the registered tasks when nothing matches.
    """
    specs = _load_specs()
    if task_id in specs:
        return specs[task_id]
    m = _ID_RE.match(task_id or "")
    if m and m.group("version") is None:
        versions = [s for s in specs.values() if s.name == m.group("name")]
        versions = [s for s in versions if not s.preview] or versions
        if versions:
            return max(versions, key=lambda s: s.version)
    broken = _broken_for(task_id or "")
    if broken is not None:
        raise ValueError(f"task {task_id!r} cannot be made: {broken}")
    names = sorted({s.name for s in specs.values()})
    hint = did_you_mean(task_id, [*names, *task_ids()])
    raise ValueError(
        f"unknown task {task_id!r}.{hint} Registered tasks: {', '.join(task_ids())} "
        f"(or a family name for its latest version: {', '.join(names)})"
    )


def resolved_config(spec: TaskSpec, overrides: dict[str, Any]):
    """The env class's default config, updated by the TOML params, then ``overrides``.

    When ``overrides`` choose a rule set the task file has a ``[rules.<name>]`` table for,
    that table's params come in between (under the caller's own keys): ``rules="paper-code"``
    brings the paper's 50-step episodes, while an explicit ``max_steps`` still wins and is
    checked by the task (a conflicting one is the task's clear error).
    """
    cls = spec.env_class()
    cfg = apply_overrides(cls.default_config(), spec.params, owner=f"{spec.task_id} (task file)")
    preset = spec.rule_params.get(overrides.get("rules")) if isinstance(overrides.get("rules"), str) else None
    if preset:
        overrides = {**{k: v for k, v in preset.items() if k not in overrides}, **overrides}
    return apply_overrides(cfg, overrides, owner=spec.task_id)


def config_hash(task_id: str, cfg: Any) -> str:
    """12-hex-digit SHA-256 of the versioned task id and its resolved parameters.

    Canonical JSON (sorted keys) makes it independent of key order. Fields declared
    ``param(..., added=True)`` are left out while at their default (see
    :func:`swarm_bench.core.config.param`), so adding such a field moves no hash.
    """
    params = dataclasses.asdict(cfg)
    for f in dataclasses.fields(cfg):
        if f.metadata.get("added") and params[f.name] == f.default:
            del params[f.name]
    payload = json.dumps({"task": task_id, "params": params},
                         sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()[:12]


def make(task_id: str, belief: bool = False, **overrides: Any):
    """Build a task environment.

    Args:
        task_id: ``"catmouse-grid-v0"`` or ``"catmouse-grid"`` (latest version).
        belief: wrap the task so each agent's observation is (local observation,
            belief features) and the belief travels in the state (IPPO with Belief).
        **overrides: task parameters; unknown keys, wrong types and impossible values
            raise ``ValueError`` naming the key and listing the valid keys/ranges.
    """
    spec = resolve(task_id)
    return make_resolved(spec, resolved_config(spec, overrides), belief)


def make_resolved(spec: TaskSpec, cfg: Any, belief: bool = False):
    """:func:`make` for a task already resolved: ``spec`` from :func:`resolve` and ``cfg`` from
    :func:`resolved_config` (so a caller that holds both does not resolve the id again)."""
    env = spec.env_class()(cfg)
    env.task_id = spec.task_id
    env.config_hash = config_hash(spec.task_id, cfg)
    if belief:
        from swarm_bench.belief.wrapper import make_belief_env

        env = make_belief_env(env)
    return env


def list_tasks() -> list[dict[str, Any]]:
    """One row per registered task: id, agents, per-agent obs/action shapes, hash, text."""
    rows = []
    for tid in task_ids():
        spec = _load_specs()[tid]
        try:
            env = make(tid)
        except ValueError as exc:  # one broken task file must not hide the others
            warnings.warn(f"{exc} (left out of the list)", TaskFileWarning, stacklevel=2)
            continue
        act = env.action_space
        act_desc = f"Discrete({act.n})" if hasattr(act, "n") else f"Box{tuple(act.shape)}"
        rows.append({
            "id": tid,
            "agents": env.num_agents,
            "obs_shape": tuple(env.observation_space.shape),
            "action": act_desc,
            "global_state": env.global_state_size,
            "config_hash": env.config_hash,
            "gym_id": spec.gym_id,
            "description": spec.description,
        })
    return rows
