"""``mujoco.mjx``, imported without its stdout chatter.

mujoco-mjx 3.17 *prints* ``Failed to import warp: ...`` to standard output when
``warp-lang`` is not installed (its optional Warp backend). Commands such as
``swarm-bench leaderboard validate --json`` promise machine-readable stdout, so every
module of ours imports MJX through here: the first import runs with stdout captured, and
what MJX said is kept in :data:`WARP_IMPORT_MESSAGE` for the one place that needs it
(choosing ``impl="warp"``), instead of being lost or printed.
"""

from __future__ import annotations

import contextlib
import io

_captured = io.StringIO()
with contextlib.redirect_stdout(_captured):
    from mujoco import mjx  # noqa: E402  (the point of this module)

#: What MJX printed on import (``""`` when the Warp backend imported cleanly).
WARP_IMPORT_MESSAGE: str = _captured.getvalue().strip()

__all__ = ["mjx", "WARP_IMPORT_MESSAGE"]
