"""Data-parallel training across devices and hosts with JAX's own runtime (no process pool).

The training program is the same one-device program of :mod:`.train`; only where its
arrays live changes. A :class:`Placement` names a 1-D ``jax.sharding.Mesh`` with axis
``"d"`` over the devices and one of two splits:

- ``"envs"`` (default): the env batch of every seed is split across devices. Env
  states, observations and global states of the ``TrainState`` are sharded along
  their env axis; parameters, optimiser state and keys are replicated. ``jit``
  partitions the rollout (vmapped over envs) without communication; each shuffled
  minibatch is constrained to stay sharded along its sample axis
  (:func:`constrain_minibatch`), so every device computes the loss on its share and
  XLA inserts the all-reduce of the gradient mean inside the compiled update. The
  arithmetic is the one-device run's (same shuffle, same minibatches), so results
  agree with a one-device run of the same total batch up to floating-point
  reassociation of the cross-device sums.
- ``"seeds"``: whole seeds are spread across devices (every leaf sharded along its
  leading seed axis); seeds never communicate.

Several hosts: start one process per host with :func:`initialize_distributed` (the
coordinator address, process count and id from flags or the usual environment
variables); ``jax.devices()`` then lists every host's devices, the mesh spans them
all, and only process 0 writes files (:func:`is_writer`). Host copies of sharded
arrays go through :func:`to_host`, which gathers across processes when needed.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

#: Name of the one mesh axis.
AXIS = "d"
SPLITS = ("envs", "seeds")


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where a run's arrays live: a mesh over ``num_devices`` devices and a split.

    ``mesh is None`` means the default single device (the plain one-device path).
    """

    mesh: Mesh | None = None
    split: str = "envs"

    @property
    def num_devices(self) -> int:
        """Devices the run is spread over (1 without a mesh)."""
        return 1 if self.mesh is None else int(self.mesh.devices.size)


def make_placement(num_devices: int | None, split: str = "envs", num_envs: int | None = None,
                   num_seeds: int | None = None) -> Placement:
    """A :class:`Placement` over the first ``num_devices`` of ``jax.devices()``.

    ``num_devices=None`` takes every device (of every host after
    :func:`initialize_distributed`). ``num_envs`` / ``num_seeds`` are checked for
    divisibility by the device count of the chosen split (``ValueError`` naming the fix).
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; use one of {SPLITS}")
    devices = jax.devices()
    n = len(devices) if num_devices is None else int(num_devices)
    if n < 1:
        raise ValueError(f"--devices must be >= 1, got {n}")
    if n > len(devices):
        raise ValueError(f"--devices {n} asks for more devices than the {len(devices)} visible "
                         f"({devices[0].platform}); lower --devices, or on CPU set "
                         "XLA_FLAGS=--xla_force_host_platform_device_count=N before starting")
    if split == "envs" and num_envs is not None and num_envs % n:
        raise ValueError(f"num_envs={num_envs} is not divisible by --devices {n}; "
                         f"pick num_envs as a multiple of {n} (e.g. num_envs={n * max(1, num_envs // n)})")
    if split == "seeds" and num_seeds is not None and num_seeds % n:
        raise ValueError(f"--seeds {num_seeds} is not divisible by --devices {n} with --split seeds; "
                         "use a multiple of the device count or --split envs")
    if n == 1 and jax.process_count() == 1:
        return Placement(None, split)
    return Placement(Mesh(np.asarray(devices[:n]), (AXIS,)), split)


def _spec(path: tuple, leaf: Any, split: str) -> PartitionSpec:
    """PartitionSpec of one seed-vmapped ``TrainState`` leaf (leading axis = seeds)."""
    if split == "seeds":
        return PartitionSpec(AXIS)
    # Env-batch leaves are the env carry's env_state / obs / gs: [seeds, envs, ...].
    names = [getattr(p, "name", None) for p in path]
    if len(names) >= 2 and names[0] == "env" and names[1] in ("env_state", "obs", "gs"):
        return PartitionSpec(None, AXIS)
    return PartitionSpec()


def state_shardings(placement: Placement, template: Any) -> Any:
    """A pytree of ``NamedSharding`` matching the seed-vmapped ``TrainState`` ``template``.

    ``template`` may hold arrays or ``jax.ShapeDtypeStruct`` leaves; ``None`` without a mesh.
    """
    if placement.mesh is None:
        return None
    return jax.tree_util.tree_map_with_path(
        lambda p, x: NamedSharding(placement.mesh, _spec(p, x, placement.split)), template)


def replicated(placement: Placement) -> NamedSharding | None:
    """Sharding of outputs every device holds in full (metrics)."""
    return None if placement.mesh is None else NamedSharding(placement.mesh, PartitionSpec())


def constrain_minibatch(placement: Placement | None, tree: Any) -> Any:
    """Keep shuffled minibatches ``[num_minibatches, samples, ...]`` sharded along samples.

    Without this, XLA may gather the shuffled batch onto every device and compute the
    whole loss on each. A no-op without a mesh or with the seed split.
    """
    if placement is None or placement.mesh is None or placement.split != "envs":
        return tree
    sharding = NamedSharding(placement.mesh, PartitionSpec(None, AXIS))
    return jax.tree.map(lambda x: jax.lax.with_sharding_constraint(x, sharding), tree)


def place(tree: Any, shardings: Any) -> Any:
    """Put a host (or single-device) pytree onto ``shardings`` (identity when ``None``)."""
    if shardings is None:
        return tree
    if jax.process_count() == 1:
        return jax.device_put(tree, shardings)

    def one(x, s):
        is_key = _is_key(x)
        data = np.asarray(jax.random.key_data(x) if is_key else x)
        arr = jax.make_array_from_callback(data.shape, s, lambda idx: data[idx])
        return jax.random.wrap_key_data(arr) if is_key else arr

    return jax.tree.map(one, tree, shardings)


def _is_key(x: Any) -> bool:
    return jax.dtypes.issubdtype(getattr(x, "dtype", np.float32), jax.dtypes.prng_key)


def to_host(tree: Any) -> Any:
    """Host copies of a (possibly sharded, possibly multi-host) pytree.

    Array leaves become NumPy arrays; PRNG key leaves stay JAX key arrays (NumPy has no
    key dtype) holding the same key data. With several processes every process must
    call this (it gathers across hosts).
    """
    if jax.process_count() == 1:
        return jax.tree.map(lambda x: x if _is_key(x) else jax.device_get(x), tree)
    from jax.experimental import multihost_utils

    def gather(x):
        if _is_key(x):
            data = multihost_utils.process_allgather(jax.random.key_data(x), tiled=True)
            return jax.random.wrap_key_data(np.asarray(data))
        return multihost_utils.process_allgather(x, tiled=True)

    return jax.tree.map(gather, tree)


def is_writer() -> bool:
    """True in the one process that writes run files (process 0)."""
    return jax.process_index() == 0


def initialize_distributed(coordinator: str | None = None, num_processes: int | None = None,
                           process_id: int | None = None) -> bool:
    """Join a multi-host run with ``jax.distributed.initialize``; returns True if it did.

    Arguments fall back to ``SWARM_BENCH_COORDINATOR`` / ``SWARM_BENCH_NUM_PROCESSES`` /
    ``SWARM_BENCH_PROCESS_ID``; if none is given anywhere and ``SWARM_BENCH_DISTRIBUTED=1``
    is set, JAX detects the cluster itself (SLURM, Open MPI, Kubernetes, ...). Must run
    before anything touches a device. Does nothing for a single-host run.
    """
    coordinator = coordinator or os.environ.get("SWARM_BENCH_COORDINATOR")
    if num_processes is None and os.environ.get("SWARM_BENCH_NUM_PROCESSES"):
        num_processes = int(os.environ["SWARM_BENCH_NUM_PROCESSES"])
    if process_id is None and os.environ.get("SWARM_BENCH_PROCESS_ID"):
        process_id = int(os.environ["SWARM_BENCH_PROCESS_ID"])
    given = [coordinator is not None, num_processes is not None, process_id is not None]
    if not any(given):
        if os.environ.get("SWARM_BENCH_DISTRIBUTED") == "1":
            jax.distributed.initialize()
            return True
        return False
    if not all(given):
        raise ValueError("a multi-host launch needs all of --coordinator HOST:PORT, --num-processes N and "
                         "--process-id I (or SWARM_BENCH_COORDINATOR / _NUM_PROCESSES / _PROCESS_ID)")
    if not 0 <= process_id < num_processes:
        raise ValueError(f"--process-id {process_id} must be in [0, {num_processes})")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                               process_id=process_id)
    return True
