"""Observation-space helpers: float32 Boxes assembled from a feature layout.

Tasks declare the bounds each feature has by construction (counts, flags, positions
normalised by the arena, relative positions normalised by the observation radius), so
Gymnasium's and PettingZoo's checkers, ``RescaleObservation`` and users see real bounds.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces


def layout_box(blocks: Sequence[tuple[int, float, float]]) -> spaces.Box:
    """A float32 ``Box`` of the concatenated feature blocks ``(size, low, high)``.

    Blocks follow the observation layout in order; ``size`` may be 0 (e.g. no other
    agents). Returns a ``Box`` of shape ``(sum of sizes,)``.
    """
    for size, low, high in blocks:
        if size < 0 or not low <= high:
            raise ValueError(f"bad feature block (size={size}, low={low}, high={high}): "
                             "need size >= 0 and low <= high")
    low = np.concatenate([np.full(size, lo, np.float32) for size, lo, _ in blocks])
    high = np.concatenate([np.full(size, hi, np.float32) for size, _, hi in blocks])
    return spaces.Box(low, high, low.shape, np.float32)
