"""The JSON Schema (draft 2020-12) of a leaderboard ``submission.json``.

This module is the single source of the submission's structure: :func:`submission_schema`
builds the schema, ``docs/submission.schema.json`` is its committed copy (a test keeps
the two identical; regenerate with ``python -m swarm_bench.leaderboard.schema``), and
:mod:`swarm_bench.leaderboard.validate` checks submissions against this very object
before it runs the board-dependent checks (seeds, budgets, hashes, files). The schema
covers only what can be said without a board; everything else is in ``validate``.

Integers are JSON integers (no fraction, e.g. ``300000`` not ``300000.0``); every number
anywhere must be finite (no ``NaN``/``Infinity``), which JSON Schema cannot express and
``validate`` enforces.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1
SLUG_PATTERN = r"^[a-z0-9]+(-[a-z0-9]+)*$"
TASK_ID_PATTERN = r"^[a-z0-9]+(-[a-z0-9]+)*-v[0-9]+$"
CONFIG_HASH_PATTERN = r"^[0-9a-f]{12,64}$"
SEED_PATTERN = r"^(0|[1-9][0-9]{0,5})$"
COMMIT_PATTERN = r"^[0-9a-f]{7,40}$"
SHA256_PATTERN = r"^[0-9a-f]{64}$"
URL_PATTERN = r"^https://[^\s/@:]+(:[0-9]{1,5})?(/[^\s]*)?$"
PARAMS_FILE_PATTERN = r"^params/[a-z0-9]+(-[a-z0-9]+)*-v[0-9]+/seed_(0|[1-9][0-9]{0,5})\.safetensors$"
LICENCE_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9.+()\- ]*$"
#: Package names ``software`` may record (``jax``/``jaxlib`` required).
SOFTWARE_KEYS = ("jax", "jaxlib", "flax", "optax", "numpy", "python", "mujoco", "mujoco-mjx")
MAX_DESCRIPTION = 2000
MAX_RETURNS = 1_000_000

_SCHEMA_PATH = Path(__file__).resolve().parents[2] / "docs" / "submission.schema.json"


def _str(description: str, max_length: int, pattern: str | None = None, min_length: int = 1) -> dict:
    out: dict[str, Any] = {"type": "string", "description": description, "minLength": min_length,
                           "maxLength": max_length}
    if pattern is not None:
        out["pattern"] = pattern
    return out


def _obj(description: str, properties: dict[str, Any], required: list[str]) -> dict:
    return {"type": "object", "description": description, "additionalProperties": False,
            "required": required, "properties": properties}


def submission_schema() -> dict[str, Any]:
    """The schema object (plain JSON data; see the module docstring)."""
    seed_result = _obj(
        "One training seed: the evaluation returns of its FINAL policy and, optionally, its parameters.",
        {
            "returns": {"type": "array", "minItems": 1, "maxItems": MAX_RETURNS,
                        "items": {"type": "number"},
                        "description": "team_return of each evaluation episode, in episode order, exactly "
                                       "board.protocol.episodes_per_seed of them (as eval.json writes them)"},
            "params": _obj(
                "The seed's policy parameters (enables 'swarm-bench leaderboard verify').",
                {"file": _str("params/<task_id>/seed_<k>.safetensors, relative to the submission folder",
                              200, PARAMS_FILE_PATTERN),
                 "sha256": _str("sha256 of the file's bytes, 64 lowercase hex digits", 64, SHA256_PATTERN)},
                ["file", "sha256"]),
        },
        ["returns"])
    architecture = _obj(
        "How the policy was built, so 'verify' can rebuild it: a swarm-bench baseline and its config.",
        {"algo": _str("baseline algorithm (ppo, ippo, ippo-belief, mappo)", 40, SLUG_PATTERN),
         "belief": {"type": "boolean", "description": "trained on the belief-wrapped task (ippo-belief)"},
         "algo_config": {"type": "object", "description": "the AlgoConfig fields of the run (config.json)"}},
        ["algo", "belief", "algo_config"])
    task_result = _obj(
        "Results of one board task.",
        {
            "config_hash": _str("config hash of the task as trained and evaluated "
                                "(swarm_bench.make(task_id).config_hash); must equal the board's",
                                64, CONFIG_HASH_PATTERN, 12),
            "env_steps": {"type": "integer", "minimum": 1,
                          "description": "env steps per seed actually used (<= the board's budget)"},
            "wall_clock_s": {"type": "number", "minimum": 0,
                             "description": "training wall-clock seconds for this task, all seeds"},
            "eval": _obj("The evaluation protocol used; must equal the board's protocol.",
                         {"episodes": {"type": "integer", "minimum": 1,
                                       "description": "evaluation episodes per seed"},
                          "eval_seed": {"type": "integer", "minimum": 0,
                                        "description": "evaluation key set "
                                                       "(swarm_bench.evaluation.eval_keys)"}},
                         ["episodes", "eval_seed"]),
            "architecture": architecture,
            "seeds": {"type": "object", "minProperties": 1, "propertyNames": {"pattern": SEED_PATTERN},
                      "additionalProperties": {"$ref": "#/$defs/seedResult"},
                      "description": "results per training seed, keyed \"0\", \"1\", ... \"N-1\" "
                                     "(all of them, N >= board.min_seeds, the same N for every task)"},
        },
        ["config_hash", "env_steps", "wall_clock_s", "eval", "seeds"])
    software = {"type": "object", "additionalProperties": False, "required": ["jax", "jaxlib"],
                "description": "versions of the software used for training",
                "properties": {k: _str(f"{k} version", 100) for k in SOFTWARE_KEYS}}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "urn:swarm-bench:leaderboard:submission:v1",
        "title": "swarm-bench leaderboard submission (submission.json)",
        "description": "One method's results on one board. Lives in "
                       "leaderboard/submissions/<yyyymmdd>_<slug>/submission.json. Integers are JSON "
                       "integers; every number must be finite; no "
                       "duplicate keys. Board-dependent rules (tasks, seeds, budgets, hashes, protocol) "
                       "are checked by 'swarm-bench leaderboard validate'.",
        "type": "object",
        "additionalProperties": False,
        "required": ["schema_version", "board", "method", "code", "licence", "swarm_bench_version",
                     "software", "devices", "hyperparameters", "results"],
        "properties": {
            "schema_version": {"const": SCHEMA_VERSION, "description": "format version of this file"},
            "board": _str("name of the board (leaderboard/boards/<board>.toml)", 64, SLUG_PATTERN),
            "method": _obj("The method.", {
                "name": _str("display name", 100),
                "slug": _str("identifier: lowercase words joined by single hyphens, <= 40 characters; the "
                             "folder is named <yyyymmdd>_<slug>", 40, SLUG_PATTERN),
                "description": _str("free text", MAX_DESCRIPTION, min_length=0),
            }, ["name", "slug"]),
            "code": _obj("Where the code that produced the results lives.", {
                "url": _str("https:// URL of the code (no credentials, no whitespace)", 500, URL_PATTERN),
                "commit": _str("commit id, 7-40 lowercase hex digits", 40, COMMIT_PATTERN, 7),
            }, ["url", "commit"]),
            "licence": _str("licence of the code and parameters (SPDX identifier, e.g. Apache-2.0)", 100,
                            LICENCE_PATTERN),
            "swarm_bench_version": _str("swarm-bench version used (one the board accepts)", 40),
            "software": software,
            "devices": _str("devices used for training, e.g. 'gpu: NVIDIA H100 80GB HBM3 (1 device(s))'",
                            500),
            "hyperparameters": {"type": "object",
                                "description": "the method's hyper-parameters: any JSON (finite numbers)"},
            "results": {"type": "object", "minProperties": 1, "propertyNames": {"pattern": TASK_ID_PATTERN},
                        "additionalProperties": {"$ref": "#/$defs/taskResult"},
                        "description": "one entry per board task, keyed by task id"},
        },
        "$defs": {"taskResult": task_result, "seedResult": seed_result},
    }


def schema_text() -> str:
    """The canonical text of ``docs/submission.schema.json`` (2-space indent, newline at the end)."""
    return json.dumps(submission_schema(), indent=2, ensure_ascii=True) + "\n"


def schema_path() -> Path:
    """Where the committed copy of the schema lives (``<repo>/docs/submission.schema.json``)."""
    return _SCHEMA_PATH


def main(argv: list[str] | None = None) -> int:
    """``python -m swarm_bench.leaderboard.schema [PATH]``: (re)write the schema file."""
    from swarm_bench.core.io import atomic_write_text

    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else schema_path()
    atomic_write_text(path, schema_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
