"""Checkpoints as data: the (seed-vmapped) TrainState as msgpack, written atomically.

File layout (msgpack maps, via :mod:`flax.serialization`)::

    {"format": "swarm-bench-checkpoint-v2",
     "sha256": hex digest of "body",
     "body": bytes of {"meta": {"update": int, "task_config_hash": str, ...},
                       "leaves": {"0": array, "1": array, ...}}}   # jax.tree.leaves order

The digest covers every byte of the arrays and the metadata, so a flipped bit anywhere
(disk, copy, a truncated download) fails the load with a one-line ``ValueError`` naming
the file, instead of silently resuming or evaluating wrong weights.

PRNG key leaves are stored as their raw ``uint32`` key data and re-wrapped on load.
Restoring needs a template state with the same structure (e.g. ``jax.eval_shape`` of
the initialiser); every leaf's shape and dtype is checked against it, so a checkpoint
from a different config fails with a clear ``ValueError`` instead of silently loading.
Nothing is pickled.

Every checkpoint of a run records the run's identity (:func:`checkpoint_meta`: seeds,
algorithm, algorithm-config digest, task config hash), and :func:`check_checkpoint`
refuses one that does not match the run's ``config.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from swarm_bench.core.io import atomic_write_bytes

FORMAT = "swarm-bench-checkpoint-v2"
_NAME = re.compile(r"^ckpt_(\d{8})\.msgpack$")
_CORRUPT_FIX = "delete it (training resumes from the newest intact checkpoint with --resume)"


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


def _is_key(x: Any) -> bool:
    return jnp.issubdtype(x.dtype, jax.dtypes.prng_key)


def state_to_bytes(state: Any, meta: dict[str, Any]) -> bytes:
    """Serialise a pytree of arrays (keys allowed) plus a JSON-like ``meta`` dict."""
    leaves = jax.tree.leaves(state)
    raw = {str(i): np.asarray(jax.random.key_data(x) if _is_key(x) else x) for i, x in enumerate(leaves)}
    body = serialization.msgpack_serialize({"meta": meta, "leaves": raw})
    return serialization.msgpack_serialize({"format": FORMAT, "sha256": hashlib.sha256(body).hexdigest(),
                                            "body": body})


class CorruptCheckpoint(ValueError):
    """A checkpoint file that cannot be used; ``reason`` says why (without the fix, which
    depends on whether an intact checkpoint is left)."""

    def __init__(self, reason: str, fix: str = _CORRUPT_FIX):
        super().__init__(f"{reason}; {fix}")
        self.reason = reason


def _payload(data: bytes, what: str) -> dict[str, Any]:
    """The checked body ``{"meta", "leaves"}`` of checkpoint bytes; :class:`CorruptCheckpoint`
    (a ``ValueError``) naming ``what``."""
    try:
        outer = serialization.msgpack_restore(data)
    except Exception as exc:  # msgpack raises several types on garbage
        raise CorruptCheckpoint(f"{what} is corrupt or not a swarm-bench checkpoint ({type(exc).__name__}: "
                                f"{exc})") from None
    ok = isinstance(outer, dict) and outer.get("format") == FORMAT and isinstance(outer.get("body"), bytes)
    if not ok:
        raise CorruptCheckpoint(f"{what} is not a {FORMAT} file (corrupt, written by something else or by a "
                                "swarm-bench without checkpoint digests)")
    if hashlib.sha256(outer["body"]).hexdigest() != outer.get("sha256"):
        raise CorruptCheckpoint(f"{what} is corrupt: its contents do not match the sha256 digest "
                                "stored in it")
    try:
        payload = serialization.msgpack_restore(outer["body"])
    except Exception as exc:
        raise CorruptCheckpoint(f"{what} is corrupt ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or "leaves" not in payload:
        raise CorruptCheckpoint(f"{what} is corrupt (no arrays)")
    return payload


def _check_name(path: Path, payload: dict[str, Any], what: str) -> None:
    """:class:`CorruptCheckpoint` when the update stored inside the checkpoint (the truth) is not
    the one its file name says: a renamed or copied file must not pass for another update."""
    meta = payload.get("meta") if isinstance(payload.get("meta"), dict) else {}
    stored = meta.get("update")
    if isinstance(stored, bool) or not isinstance(stored, int) or stored != _update_of(path):
        want = f"ckpt_{stored:08d}.msgpack" if isinstance(stored, int) and stored >= 0 else None
        raise CorruptCheckpoint(
            f"{what} holds update {stored!r} but its name says {_update_of(path)} (renamed or copied)",
            f"rename it back to {want}, or delete it" if want else _CORRUPT_FIX)


def state_from_bytes(template: Any, data: bytes, what: str = "checkpoint") -> tuple[Any, dict[str, Any]]:
    """Inverse of :func:`state_to_bytes`; ``template`` gives structure, shapes and dtypes.

    ``template`` leaves may be arrays or ``jax.ShapeDtypeStruct`` (from ``jax.eval_shape``).
    Raises ``ValueError`` naming ``what`` when the bytes are corrupt or do not match.
    """
    payload = _payload(data, what)
    t_leaves, treedef = jax.tree.flatten(template)
    stored = payload["leaves"]
    if not isinstance(stored, dict) or len(stored) != len(t_leaves):
        n = len(stored) if isinstance(stored, dict) else "?"
        raise ValueError(f"{what} holds {n} arrays but this run's state has {len(t_leaves)}; it was "
                         "written for a different algorithm/config")
    out = []
    for i, t in enumerate(t_leaves):
        arr = stored.get(str(i))
        if not isinstance(arr, np.ndarray):
            raise ValueError(f"{what}: array {i} is missing or not an array (corrupt file)")
        if _is_key(t):
            want_shape = tuple(jax.eval_shape(jax.random.key_data, t).shape)
            want_dtype = np.dtype(np.uint32)
        else:
            want_shape, want_dtype = tuple(t.shape), np.dtype(t.dtype)
        if tuple(arr.shape) != want_shape or arr.dtype != want_dtype:
            raise ValueError(f"{what}: array {i} has shape {arr.shape} dtype {arr.dtype}, expected "
                             f"{want_shape} {want_dtype}; it was written for a different config")
        if _is_key(t):
            key = jax.random.wrap_key_data(jnp.asarray(arr))  # the default PRNG impl, as in training
            if key.dtype != t.dtype:
                raise ValueError(f"{what}: key array {i} restores as {key.dtype}, expected {t.dtype}; "
                                 "the run used another jax_default_prng_impl")
            out.append(key)
        else:
            out.append(jnp.asarray(arr))
    return jax.tree.unflatten(treedef, out), dict(payload.get("meta") or {})


def checkpoint_path(ckpt_dir: str | os.PathLike, update: int) -> Path:
    """``<ckpt_dir>/ckpt_<update:08d>.msgpack``."""
    return Path(ckpt_dir) / f"ckpt_{int(update):08d}.msgpack"


def save_checkpoint(ckpt_dir: str | os.PathLike, state: Any, meta: dict[str, Any], keep: int = 3) -> Path:
    """Write ``state`` atomically as the checkpoint of ``meta["update"]``; keep the newest ``keep``.

    Checkpoints numbered after this one are deleted: training only moves forward, so a
    later-numbered file is one this run abandoned (a corrupt checkpoint it fell back
    from) and must never win the pruning over the checkpoint just written.
    """
    path = checkpoint_path(ckpt_dir, meta["update"])
    atomic_write_bytes(path, state_to_bytes(state, meta))
    mine = []
    for p in list_checkpoints(ckpt_dir):
        if _update_of(p) > int(meta["update"]):
            p.unlink(missing_ok=True)
        else:
            mine.append(p)
    for old in mine[:-keep]:
        old.unlink(missing_ok=True)
    return path


def _update_of(path: Path) -> int:
    return int(_NAME.match(path.name).group(1))


def list_checkpoints(ckpt_dir: str | os.PathLike) -> list[Path]:
    """Checkpoint files in ``ckpt_dir``, oldest first."""
    d = Path(ckpt_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.iterdir() if _NAME.match(p.name))


def _checkpoint_limit(template: Any) -> int:
    """Bytes a checkpoint of ``template``'s state can take: its arrays' bytes (msgpack adds a
    few bytes per array) with 10% and 1 MB of room for the metadata."""
    total = 0
    for x in jax.tree.leaves(template):
        try:
            item = np.dtype(x.dtype).itemsize
        except (TypeError, AttributeError):  # a PRNG key array (an extended dtype): its raw words
            item = 16
        total += int(np.prod(getattr(x, "shape", ()))) * item
    return int(total * 1.1) + (1 << 20)


def load_latest(ckpt_dir: str | os.PathLike, template: Any, fallback: bool = False,
                warn: Callable[[str], None] | None = None) -> tuple[Any, dict[str, Any], Path]:
    """Restore the newest checkpoint in ``ckpt_dir``; returns ``(state, meta, path)``.

    Raises ``ValueError`` (one line, naming the file) when there is none or the newest is
    corrupt, or when the update stored inside a checkpoint differs from its file name (the
    stored update is the truth: a renamed file never passes for a later update). With ``fallback``
    a corrupt checkpoint is skipped with a warning (``warn``,
    default :func:`warnings.warn`) and the next older one is tried; ``ValueError`` when
    none is intact. A checkpoint that does not fit ``template`` (another config) always
    raises: falling back past it would hide a mixed-up run directory.
    """
    ckpts = list_checkpoints(ckpt_dir)
    if not ckpts:
        raise ValueError(f"no checkpoint (ckpt_*.msgpack) in {ckpt_dir}; the run saved none yet")
    warn = warn or (lambda msg: warnings.warn(msg, stacklevel=3))
    from swarm_bench.core.bounded import read_bounded

    limit = _checkpoint_limit(template)
    for path in reversed(ckpts):
        try:
            # Bounded: a link, a FIFO or a file far larger than this run's state is refused
            # before it is opened or read (UnsafeFile is a ValueError: the fallback applies).
            data = read_bounded(path, limit)
            _check_name(path, _payload(data, f"checkpoint {path}"), f"checkpoint {path}")
        except (ValueError, OSError) as exc:
            if not fallback:
                raise ValueError(str(exc)) from None
            if path == ckpts[0]:
                # Nothing left to fall back to: "delete it, training resumes from the newest
                # intact one" would be wrong advice here.
                reason = getattr(exc, "reason", str(exc))
                raise ValueError(f"no intact checkpoint left in {ckpt_dir} (the oldest: {reason}); the run "
                                 "cannot continue: restore its checkpoints/ from a copy, or train again into "
                                 "a new --out") from None
            warn(f"{exc}; falling back to the previous checkpoint")
            continue
        state, meta = state_from_bytes(template, data, what=f"checkpoint {path}")
        return state, meta, path
    raise AssertionError("unreachable")
