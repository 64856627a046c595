"""Policy parameters as safetensors files (data only: never pickle).

A leaderboard parameter file holds one seed's parameter pytree (e.g. the flax params
dict ``{"actor": {"params": {"Dense_0": {"kernel": ...}}}, "critic": ...}``) as float32
tensors named by their path joined with ``"/"`` (``"actor/params/Dense_0/kernel"``),
with string metadata ``{"format": "swarm-bench-params-v1", "task_id", "algo", "seed",
"tensors_sha256"}``. ``tensors_sha256`` (:func:`tensors_digest`) covers every tensor's name,
dtype, shape and bytes and is checked by every reader, so a flipped byte in the array data
is an error naming the file, never a silently different policy. Files written before the
digest existed (the first baseline entries) are checked against the sha256 their
``submission.json`` records instead (``load_params(..., sha256=...)``).

Loading needs a template pytree with the expected structure, shapes and dtypes (e.g.
``jax.eval_shape`` of the network initialiser); every tensor is checked against it, so
a file for another architecture fails with a ``ValueError`` naming the tensor.
"""

from __future__ import annotations

import hashlib
import os
from typing import Any

import numpy as np

FORMAT = "swarm-bench-params-v1"
#: Metadata keys a parameter file must carry (besides ``format``).
METADATA_KEYS = ("task_id", "algo", "seed")
#: Metadata key of the digest of the tensors.
DIGEST_KEY = "tensors_sha256"


def _path_name(path: tuple[Any, ...]) -> str:
    import jax

    parts = []
    for p in path:
        if isinstance(p, jax.tree_util.DictKey):
            part = p.key
        elif isinstance(p, jax.tree_util.GetAttrKey):
            part = p.name
        elif isinstance(p, jax.tree_util.SequenceKey):
            part = p.idx
        else:  # FlattenedIndexKey and future kinds
            part = getattr(p, "key", p)
        part = str(part)
        if not part or "/" in part:
            raise ValueError(f"parameter path element {part!r} is empty or contains '/'; tensor names "
                             "join path elements with '/', so rename that module or parameter")
        parts.append(part)
    return "/".join(parts)


def flatten_params(params: Any) -> dict[str, np.ndarray]:
    """``{"a/b/kernel": float32 array}`` of a parameter pytree (path elements joined by ``/``).

    Raises ``ValueError`` for a leaf that is not float32 (parameters are never cast
    silently) or a path element containing ``/``.
    """
    import jax

    leaves, _ = jax.tree_util.tree_flatten_with_path(params)
    out: dict[str, np.ndarray] = {}
    for path, leaf in leaves:
        name = _path_name(path)
        arr = np.asarray(leaf)
        if arr.dtype != np.float32:
            raise ValueError(f"parameter {name!r} has dtype {arr.dtype}; leaderboard parameter files hold "
                             "float32 tensors only: convert the params to float32 first")
        if name in out:
            raise ValueError(f"two parameters flatten to the same name {name!r}")
        out[name] = np.ascontiguousarray(arr)
    if not out:
        raise ValueError("the parameter pytree has no array leaves")
    return out


def tensors_digest(tensors: dict[str, np.ndarray]) -> str:
    """SHA-256 hex over every tensor's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(tensors):
        a = np.ascontiguousarray(tensors[name])
        h.update(f"{name}|{a.dtype.str}|{list(a.shape)}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def params_to_bytes(params: Any, metadata: dict[str, Any]) -> bytes:
    """The safetensors bytes of ``params`` with ``metadata`` (``task_id``, ``algo``, ``seed``).

    Metadata values are stored as strings; ``format`` and ``tensors_sha256`` are added.
    """
    from safetensors.numpy import save

    missing = [k for k in METADATA_KEYS if k not in metadata]
    if missing:
        raise ValueError(f"params metadata lacks {missing}; give task_id, algo and seed")
    meta = {str(k): str(v) for k, v in metadata.items()}
    meta["format"] = FORMAT
    tensors = flatten_params(params)
    meta[DIGEST_KEY] = tensors_digest(tensors)
    return save(tensors, metadata=meta)


def save_params(path: str | os.PathLike, params: Any, metadata: dict[str, Any]) -> str:
    """Write ``params`` to ``path`` atomically (see :func:`params_to_bytes`); returns its sha256 hex."""
    from swarm_bench.core.io import atomic_write_bytes

    data = params_to_bytes(params, metadata)
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def read_params_bytes(data: bytes, what: str = "params file") -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Parse safetensors bytes into ``({name: array}, metadata)``; ``ValueError`` if corrupt.

    Uses ``safetensors.numpy`` only (no pickle, no code execution). When the metadata
    carries ``tensors_sha256`` the tensors must match it.
    """
    from safetensors import SafetensorError
    from safetensors.numpy import load

    try:
        tensors = load(data)
    except (SafetensorError, ValueError, OSError) as exc:
        raise ValueError(f"{what} is not a valid safetensors file ({exc})") from None
    meta = safetensors_metadata(data, what)
    if DIGEST_KEY in meta and tensors_digest(tensors) != meta[DIGEST_KEY]:
        raise ValueError(f"{what} is corrupt: its tensors do not match the {DIGEST_KEY} digest in its "
                         "metadata; restore the file or write it again with save_params")
    return tensors, meta


def safetensors_metadata(data: bytes, what: str = "params file") -> dict[str, str]:
    """The ``__metadata__`` dict of safetensors bytes (header parsed as JSON; ``ValueError`` if bad)."""
    import json

    if len(data) < 8:
        raise ValueError(f"{what} is too short to be a safetensors file")
    n = int.from_bytes(data[:8], "little")
    if n > len(data) - 8:
        raise ValueError(f"{what}: header length {n} exceeds the file")
    try:
        header = json.loads(data[8:8 + n].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{what}: safetensors header is not JSON ({exc})") from None
    meta = header.get("__metadata__", {}) if isinstance(header, dict) else None
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise ValueError(f"{what}: safetensors __metadata__ must map strings to strings")
    return dict(meta)


def load_params(path: str | os.PathLike, template: Any, sha256: str | None = None) -> Any:
    """Load a parameter file into the structure of ``template``.

    Args:
        path: a file written by :func:`save_params`.
        template: pytree with the expected structure; leaves are arrays or
            ``jax.ShapeDtypeStruct`` (e.g. from ``jax.eval_shape``).
        sha256: the file's expected sha256 (hex; e.g. from submission.json), checked
            when given. A file with neither an embedded ``tensors_sha256`` nor an
            expected ``sha256`` is refused: nothing could tell a corrupt one.

    Returns:
        a pytree like ``template`` whose leaves are float32 NumPy arrays.

    Raises ``ValueError`` naming the tensor when names, shapes or dtypes differ, or the
    file is not a swarm-bench parameter file.
    """
    import jax

    with open(path, "rb") as fh:
        data = fh.read()
    what = os.fspath(path)
    if sha256 is not None and hashlib.sha256(data).hexdigest() != sha256:
        raise ValueError(f"{what}: sha256 is {hashlib.sha256(data).hexdigest()}, expected {sha256}; the file "
                         "is corrupt or was replaced: restore it")
    tensors, meta = read_params_bytes(data, what)
    if sha256 is None and DIGEST_KEY not in meta:
        raise ValueError(f"{what} carries no {DIGEST_KEY} digest; load it with the sha256 its "
                         "submission.json records (load_params(..., sha256=...)) or write it again")
    if meta.get("format") != FORMAT:
        raise ValueError(f"{what}: metadata format is {meta.get('format')!r}, not {FORMAT!r}")
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    names = [_path_name(p) for p, _ in leaves]
    missing = [n for n in names if n not in tensors]
    extra = sorted(set(tensors) - set(names))
    if missing:
        raise ValueError(f"{what}: tensor {missing[0]!r} expected by the architecture is missing "
                         f"({len(missing)} missing in all); the file belongs to another architecture")
    if extra:
        raise ValueError(f"{what}: tensor {extra[0]!r} is not part of the architecture "
                         f"({len(extra)} unexpected in all); the file belongs to another architecture")
    out = []
    for (_, want), name in zip(leaves, names, strict=True):
        arr = tensors[name]
        shape, dtype = tuple(np.shape(want)), np.dtype(want.dtype)
        if arr.dtype != dtype:
            raise ValueError(f"{what}: tensor {name!r} has dtype {arr.dtype}, the architecture "
                             f"expects {dtype}")
        if tuple(arr.shape) != shape:
            raise ValueError(f"{what}: tensor {name!r} has shape {tuple(arr.shape)}, the architecture "
                             f"expects {shape}")
        out.append(arr)
    return jax.tree_util.tree_unflatten(treedef, out)
