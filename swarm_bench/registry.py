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
from functools import lru_cache
from typing import Any

from swarm_bench.core.config import apply_overrides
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

    @property
    def task_id(self) -> str:
        """Versioned id, e.g. ``"catmouse-grid-v0"``."""
        return f"{self.name}-v{self.version}"

    def env_class(self) -> type:
        """Import and return the environment class named by ``entry_point``."""
        module, _, attr = self.entry_point.partition(":")
        return getattr(importlib.import_module(module), attr)


@lru_cache(maxsize=1)
def _load_specs() -> dict[str, TaskSpec]:
    specs: dict[str, TaskSpec] = {}
    for path in sorted(tasks_dir().glob("*.toml")):
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
        missing = {"id", "version", "entry_point", "description"} - raw.keys()
        if missing:
            raise RuntimeError(f"task file {path.name} lacks keys {sorted(missing)}")
        spec = TaskSpec(
            name=raw["id"],
            version=int(raw["version"]),
            entry_point=raw["entry_point"],
            description=raw["description"].strip(),
            params=dict(raw.get("params", {})),
            gym_id=raw.get("gym_id", ""),
            source=path.name,
            preview=bool(raw.get("preview", False)),
        )
        if spec.task_id in specs:
            raise RuntimeError(f"task {spec.task_id} declared twice ({path.name})")
        specs[spec.task_id] = spec
    return specs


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
    names = sorted({s.name for s in specs.values()})
    raise ValueError(
        f"unknown task {task_id!r}. Registered tasks: {', '.join(task_ids())} "
        f"(or a family name for its latest version: {', '.join(names)})"
    )


def resolved_config(spec: TaskSpec, overrides: dict[str, Any]):
    """The env class's default config, updated by the TOML params, then ``overrides``."""
    cls = spec.env_class()
    cfg = apply_overrides(cls.default_config(), spec.params, owner=f"{spec.task_id} (task file)")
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
    cfg = resolved_config(spec, overrides)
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
        env = make(tid)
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
