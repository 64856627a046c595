"""Device memory: how much there is, recognising out-of-memory errors, and halving a size until it fits.

XLA reports an allocation that does not fit as ``RESOURCE_EXHAUSTED`` inside whatever
exception class the backend raises, so the test is on the message. Used by the training
driver's out-of-memory hint and by the throughput benchmark's ``--batch`` hint.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any


def device_memory_bytes(device: Any = None) -> tuple[int | None, str]:
    """``(bytes, what)``: the memory one device can allocate and what it is, e.g.
    ``(85_000_000_000, "NVIDIA H100 80GB HBM3 memory")``; on CPU the machine's physical memory
    (``"host memory"``). ``(None, ...)`` when neither is known."""
    import jax

    device = device if device is not None else jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:  # some backends do not report: fall back to the host's memory
        stats = {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"]), f"{device.device_kind} memory"
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "host memory"
    except (ValueError, OSError, AttributeError):
        return None, "host memory"


def format_bytes(n: float) -> str:
    """``n`` bytes in short units: ``"512 B"``, ``"3.2 GiB"``, ``"275 TiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


def is_out_of_memory(exc: BaseException) -> bool:
    """True for XLA's out-of-memory error (``RESOURCE_EXHAUSTED``), whatever class carries it."""
    return "RESOURCE_EXHAUSTED" in str(exc)


def largest_fitting_batch(try_batch: Callable[[int], Any], failed: int, max_tries: int = 30) -> int | None:
    """Largest of ``failed // 2, failed // 4, ...`` for which ``try_batch(b)`` does not run out of memory.

    ``try_batch`` raises on failure (other errors propagate). None when even 1 fails.
    """
    b = failed // 2
    for _ in range(max_tries):
        if b < 1:
            return None
        try:
            try_batch(b)
            return b
        except Exception as exc:
            if not is_out_of_memory(exc):
                raise
        b //= 2
    return None
