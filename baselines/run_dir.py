"""A run directory's ``config.json`` and its lock: the format, reading it back, and who may write.

A run directory holds::

    config.json          task id, config hash, task overrides + resolved params, belief flag,
                         algorithm name + full config, seeds, budget, versions, device
    metrics.jsonl        one JSON line per train chunk (per-seed training metrics)
    train_episodes.jsonl one JSON line per train chunk: every training episode's team return
    eval_history.jsonl   one line per (evaluation step, seed): the raw episode metrics
    eval.json            marl-eval layout (swarm_bench.evaluation.write_eval_json)
    checkpoints/         ckpt_<update>.msgpack: the seed-vmapped TrainState as data (.checkpoint)
    learning_curve.png   evaluation curve beside the training curve (baselines/curves.py)
    reference_returns.json  random and greedy team returns on the evaluation keys (cached)
    rollout.mp4          one episode of the final policy (train --video: .video)

    .lock                held (``flock``) by the one process writing the directory

Everything a later process needs (``--resume``, ``swarm-bench eval``) is rebuilt from
``config.json`` (:func:`.loading.build_from_config`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jax
import numpy as np

import swarm_bench
from swarm_bench.core.config import to_dict
from swarm_bench.core.io import try_lock, unlock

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


def make_run_config(task: Any, algo: str, cfg: Any, seeds: list[int], total_steps: int, eval_every: int,
                    eval_episodes: int, belief: bool, setup: Any) -> dict[str, Any]:
    """The ``config.json`` object of a new run.

    ``task`` is the :class:`.create_run.ResolvedTask` (spec, typed overrides, resolved
    config), ``cfg`` the algorithm config, ``setup`` the training :class:`~.train.Setup`.
    """
    return {
        "format": RUN_FORMAT,
        "task_id": task.task_id,
        "task_config_hash": setup.env.config_hash,
        "task_overrides": dict(task.overrides),
        "task_params": to_dict(task.cfg),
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


def seeds_text(seeds: list[int], limit: int = 80) -> str:
    """A run's seeds for a message, at most ``limit`` characters: ``[0, 1, 2]``, or
    ``0..99999 (100000 seeds)`` for a range, or the first and last few with the count."""
    text = repr([int(s) for s in seeds[: limit // 2 + 1]]) if len(seeds) <= limit // 2 else None
    if text is not None and len(text) <= limit:
        return text
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}..{seeds[-1]} ({len(seeds)} seeds)"
    head = ", ".join(str(int(s)) for s in seeds[:3])
    return f"[{head}, ..., {int(seeds[-1])}] ({len(seeds)} seeds)"[:limit]


#: ``config.json`` of a run is a few kB; 8 MB holds any a run can write (long seed lists).
CONFIG_LIMIT = 8 << 20


def read_run_config(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Parse ``run_dir/config.json``; ``ValueError`` when missing or malformed."""
    from swarm_bench.core.bounded import read_text_bounded

    path = Path(run_dir) / "config.json"
    if not os.path.lexists(path):
        raise ValueError(f"{run_dir} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    try:
        # Through the bounded reader: a link, a FIFO or a huge file is refused in one line
        # before it is opened (a run directory may come from someone else).
        cfg = json.loads(read_text_bounded(path, CONFIG_LIMIT))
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
    fd = try_lock(path)
    if fd is None:
        raise ValueError(f"{run_dir} is being written by another swarm-bench process (it holds {path}); "
                         "wait for it to finish, or use another directory")
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        unlock(fd)


def is_locked(run_dir: str | os.PathLike) -> bool:
    """True while another process holds ``run_dir``'s lock (a training that is still running)."""
    path = Path(run_dir) / LOCK_NAME
    if not path.is_file():
        return False
    try:
        fd = try_lock(path)
    except OSError:  # a read-only copy of a run: nobody writes it
        return False
    if fd is None:
        return True
    unlock(fd)
    return False
