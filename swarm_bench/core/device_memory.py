"""Out-of-device-memory errors: recognising them, and halving a size until it fits.

XLA reports an allocation that does not fit as ``RESOURCE_EXHAUSTED`` inside whatever
exception class the backend raises, so the test is on the message. Used by the training
driver's out-of-memory hint and by the throughput benchmark's ``--batch`` hint.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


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
