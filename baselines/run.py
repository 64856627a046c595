"""Run directories: what ``swarm-bench train`` writes, and how to load a trained policy.

A run directory holds::

    config.json          task id, config hash, task overrides + resolved params, belief flag,
                         algorithm name + full config, seeds, budget, versions, device
    metrics.jsonl        one JSON line per train chunk (per-seed training metrics)
    train_episodes.jsonl one JSON line per train chunk: every training episode's team return
    eval_history.jsonl   one line per (evaluation step, seed): the raw episode metrics
    eval.json            marl-eval layout (swarm_bench.evaluation.write_eval_json)
    checkpoints/         ckpt_<update>.msgpack: the seed-vmapped TrainState as data
    learning_curve.png   evaluation curve (95% interval over seeds, random/greedy lines) beside
                         the training curve (baselines/curves.py)
    reference_returns.json  random and greedy team returns on the evaluation keys (cached)
    rollout.mp4          one episode of the final policy (train --video)

    .lock                held (``flock``) by the one process writing the directory

Everything a later process needs (``--resume``, ``swarm-bench eval``) is rebuilt from
``config.json`` by :func:`build_from_config`. A run directory belongs to one run: every
checkpoint records the run's seeds, algorithm, algorithm-config digest and task config
hash, and :func:`check_checkpoint` refuses one that does not match ``config.json``.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jax
import numpy as np

import swarm_bench
from swarm_bench.baselines.checkpoint import load_latest
from swarm_bench.baselines.config import AlgoConfig, check_algo
from swarm_bench.baselines.train import Setup, make_setup, seed_keys, vmapped_init
from swarm_bench.core.config import apply_overrides, to_dict
from swarm_bench.registry import resolve, resolved_config

RUN_FORMAT = "swarm-bench-run-v1"
#: Keys of config.json every reader relies on, with their JSON types.
_REQUIRED = {"task_id": str, "task_config_hash": str, "task_overrides": dict, "belief": bool, "algo": str,
             "algo_config": dict, "seeds": list, "total_steps": int, "num_updates": int,
             "steps_per_update": int, "eval_every": int, "eval_episodes": int, "eval_seed": int}
#: The lock file of a run directory.
LOCK_NAME = ".lock"


def versions() -> dict[str, str]:
    """Versions of the packages that determine a run's numbers."""
    import flax
    import optax

    out = {"swarm_bench": swarm_bench.__version__, "jax": jax.__version__, "flax": flax.__version__,
           "optax": optax.__version__, "numpy": np.__version__, "python": platform.python_version()}
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return out


def device_description() -> str:
    """E.g. ``"cpu: cpu (2 devices)"`` or ``"gpu: NVIDIA H100 80GB HBM3"``."""
    devs = jax.devices()
    return f"{jax.default_backend()}: {devs[0].device_kind} ({len(devs)} device(s))"


def make_run_config(task: str, task_overrides: dict[str, Any], algo: str, cfg: AlgoConfig,
                    seeds: list[int], total_steps: int, eval_every: int, eval_episodes: int,
                    belief: bool, setup: Setup) -> dict[str, Any]:
    """The ``config.json`` object of a new run (``task_overrides`` already validated)."""
    spec = resolve(task)
    task_cfg = resolved_config(spec, task_overrides)
    return {
        "format": RUN_FORMAT,
        "task_id": spec.task_id,
        "task_config_hash": setup.env.config_hash,
        "task_overrides": {k: getattr(task_cfg, k) for k in task_overrides},
        "task_params": to_dict(task_cfg),
        "belief": bool(belief),
        "algo": algo,
        "algo_config": to_dict(cfg),
        "seeds": [int(s) for s in seeds],
        "total_steps": int(total_steps),
        "num_updates": setup.num_updates,
        "steps_per_update": setup.steps_per_update,
        "eval_every": int(eval_every),
        "eval_episodes": int(eval_episodes),
        "eval_seed": 0,
        "versions": versions(),
        "device": device_description(),
    }


def new_run(task: str, task_overrides: dict[str, Any], algo: str, algo_overrides: dict[str, Any],
            seeds: list[int], total_steps: int, eval_every: int | None = None, eval_episodes: int = 100,
            placement: Any = None) -> tuple[dict[str, Any], Any, Setup]:
    """``(run_cfg, env, setup)`` of a new run, shared by ``swarm-bench train`` and experiments.

    Validates the overrides (``ValueError`` naming the key), builds the (belief-wrapped
    where the algorithm needs it) task and the training :class:`Setup` for
    ``total_steps`` env steps per seed, optionally spread over ``placement``
    (:func:`.train.with_placement`); ``eval_every`` defaults to about 10 evaluations.
    """
    from swarm_bench.baselines.config import ALGORITHMS, algo_config
    from swarm_bench.baselines.driver import default_eval_every
    from swarm_bench.baselines.train import with_placement

    check_algo(algo)
    spec = resolve(task)
    cfg = algo_config(algo, algo_overrides)
    belief = ALGORITHMS[algo][2]
    env = swarm_bench.make(spec.task_id, belief=belief, **task_overrides)
    setup = make_setup(env, algo, cfg, total_steps)
    if placement is not None:
        setup = with_placement(setup, placement)
    eval_every = eval_every or default_eval_every(total_steps)
    run_cfg = make_run_config(spec.task_id, task_overrides, algo, cfg, seeds, total_steps, eval_every,
                              eval_episodes, belief, setup)
    return run_cfg, env, setup


def read_run_config(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Parse ``run_dir/config.json``; ``ValueError`` when missing or malformed."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != RUN_FORMAT:
        raise ValueError(f"{path} is not a {RUN_FORMAT} config")
    for key, kind in _REQUIRED.items():
        v = cfg.get(key)
        if key not in cfg or not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            what = "lacks" if key not in cfg else f"has a {type(v).__name__} for"
            raise ValueError(f"{path} {what} '{key}' (a JSON {kind.__name__} written by 'swarm-bench "
                             "train'); the file was edited or truncated: restore it from the run's original "
                             "config.json")
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in cfg["seeds"]) or not cfg["seeds"]:
        raise ValueError(f"{path}: 'seeds' must be a non-empty list of integers; restore the original file")
    return cfg


def config_digest(obj: Any) -> str:
    """SHA-256 hex of a JSON object in canonical form (sorted keys): e.g. a run's ``algo_config``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, allow_nan=False).encode()).hexdigest()


def checkpoint_meta(run_cfg: dict[str, Any], update: int) -> dict[str, Any]:
    """Metadata stored in every checkpoint of a run: the update and the run's identity."""
    return {"update": int(update), "task_config_hash": run_cfg["task_config_hash"], "algo": run_cfg["algo"],
            "seeds": [int(s) for s in run_cfg["seeds"]],
            "algo_config_sha256": config_digest(run_cfg["algo_config"])}


def check_checkpoint(meta: dict[str, Any], run_cfg: dict[str, Any], path: os.PathLike | str) -> None:
    """``ValueError`` naming ``path`` when a checkpoint belongs to another run than ``run_cfg``.

    Compares seeds, algorithm, algorithm config (digest) and task config hash, so weights
    of another run that ended up in this directory are never resumed or evaluated.
    """
    want = checkpoint_meta(run_cfg, 0)
    for key in ("task_config_hash", "algo", "seeds", "algo_config_sha256"):
        if meta.get(key) != want[key]:
            raise ValueError(f"checkpoint {path} belongs to another run ({key} {meta.get(key)!r}, "
                             f"config.json says {want[key]!r}); delete it, or evaluate the run it came from")


def check_new_run_dir(run_dir: str | os.PathLike) -> None:
    """``ValueError`` unless ``run_dir`` can hold a new run: absent, or an empty directory.

    A non-empty directory could hold another run's files (its ``checkpoints/``), which
    would then be pruned, resumed or evaluated as this run's; a file is not a directory.
    """
    d = Path(run_dir)
    if d.exists() and not d.is_dir():
        raise ValueError(f"--out {d} is a file, not a directory; give the path of a new directory")
    if (d / "config.json").exists():
        raise ValueError(f"{d} already holds a run; use --resume {d} or another --out")
    other = sorted(p.name for p in d.iterdir() if p.name != LOCK_NAME) if d.is_dir() else []
    if other:
        raise ValueError(f"--out {d} is not empty ({len(other)} entries, e.g. {other[0]!r}) and holds no "
                         "run; give a new or empty directory so no other files mix with this run's")


@contextlib.contextmanager
def run_lock(run_dir: str | os.PathLike) -> Iterator[None]:
    """Hold ``run_dir/.lock`` exclusively while writing the run directory.

    ``flock`` locks die with their process, so a killed run never leaves a stale lock.
    A second writer fails at once with a ``ValueError`` (no waiting, no interleaved files).
    """
    path = Path(run_dir) / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ValueError(f"{run_dir} is being written by another swarm-bench process (it holds {path}); "
                         "wait for it to finish, or use another directory") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # closing releases the lock


def build_from_config(run_cfg: dict[str, Any]) -> tuple[Any, Setup]:
    """Rebuild the task env and the training :class:`Setup` from a ``config.json`` object.

    Checks that the rebuilt task has the recorded config hash (``ValueError`` if the
    task definition changed since the run was made).
    """
    algo = run_cfg["algo"]
    check_algo(algo)
    env = swarm_bench.make(run_cfg["task_id"], belief=bool(run_cfg["belief"]), **run_cfg["task_overrides"])
    if env.config_hash != run_cfg["task_config_hash"]:
        raise ValueError(
            f"task {run_cfg['task_id']} now has config hash {env.config_hash}, but the run was made with "
            f"{run_cfg['task_config_hash']}; the task definition changed, so this run cannot be loaded"
        )
    cfg = apply_overrides(AlgoConfig(), run_cfg["algo_config"], owner=f"{algo} (config.json)")
    return env, make_setup(env, algo, cfg, int(run_cfg["total_steps"]))


def state_template(setup: Setup, seeds: list[int]) -> Any:
    """Shapes/dtypes of the seed-vmapped TrainState (no computation: ``jax.eval_shape``)."""
    return jax.eval_shape(lambda k: vmapped_init(setup, k), seed_keys(seeds))


def seed_slice(tree: Any, i: int) -> Any:
    """The ``i``-th seed of a seed-vmapped pytree."""
    return jax.tree.map(lambda x: x[i], tree)


def load_run(run_dir: str | os.PathLike) -> tuple[Any, Setup, dict[int, Any], int]:
    """``(env, setup, params_by_seed, step)`` of a run's latest checkpoint.

    ``env`` is the task env (belief-wrapped when the run used ``ippo-belief``, not
    auto-reset), ``setup`` the training :class:`Setup` (its ``policy`` is the
    actor-critic), ``{seed: params}`` and the env steps per seed the checkpoint was
    trained for. Raises ``ValueError`` for a missing/corrupt checkpoint, one of another
    run (:func:`check_checkpoint`) or a changed task config.
    """
    run_cfg = read_run_config(run_dir)
    env, setup = build_from_config(run_cfg)
    seeds = [int(s) for s in run_cfg["seeds"]]
    state, meta, path = load_latest(Path(run_dir) / "checkpoints", state_template(setup, seeds))
    check_checkpoint(meta, run_cfg, path)
    params = {s: seed_slice(state.params, i) for i, s in enumerate(seeds)}
    step = int(meta["update"]) * setup.steps_per_update
    return env, setup, params, step


def load_policy(run_dir: str | os.PathLike):
    """Load the latest checkpoint of a run for evaluation.

    Returns ``(env, act_fn, params_by_seed, step)``: as :func:`load_run`, with the
    deterministic policy ``act_fn(params, obs [n_agents, obs_dim], global_state, key) ->
    actions`` in place of the setup. The public form is
    :func:`swarm_bench.baselines.load_policy` (a callable :class:`~.inference.Policy`).
    """
    env, setup, params, step = load_run(run_dir)
    return env, make_act_fn(setup), params, step


def make_act_fn(setup: Setup):
    """The deterministic evaluation policy of a run (shared by train-time and ``swarm-bench eval``)."""
    return setup.policy.act
