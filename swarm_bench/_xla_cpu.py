"""Work around an XLA CPU scheduler deadlock in jaxlib 0.10.x.

On jaxlib 0.10.2 (the CPU build CI and the Quickstart install) some large jitted
programs never finish on the CPU: the main thread waits in ``BlockUntilReady`` while
every worker of XLA's thread pools sleeps. We hit it with ``swarm-bench train
catmouse-grid --algo ppo --seeds 5`` (4 of 5 tries of a 20k-step run hung; with 3 seeds
it finished), and the same symptom is known for MJX with contacts at batch >= 1024.
Disabling XLA's concurrency-optimised CPU scheduler made the hanging command finish.

XLA reads ``XLA_FLAGS`` once, when JAX first initialises a backend, so the flag is
appended at ``import swarm_bench`` time if no backend exists yet. It is added only
for jaxlib 0.10.x, where the flag was verified to exist (an unknown flag would abort
XLA), and never when the user already set it. Set ``SWARM_BENCH_NO_XLA_WORKAROUND=1``
to skip it.
"""

from __future__ import annotations

import os
import sys

FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def _backend_initialised() -> bool:
    xb = sys.modules.get("jax._src.xla_bridge")
    return bool(getattr(xb, "_backends", None)) if xb is not None else False


def apply() -> bool:
    """Append :data:`FLAG` to ``XLA_FLAGS`` when it is safe and useful; True if added."""
    if os.environ.get("SWARM_BENCH_NO_XLA_WORKAROUND"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_enable_concurrency_optimized_scheduler" in flags or _backend_initialised():
        return False
    try:
        from importlib.metadata import version

        jaxlib_version = version("jaxlib")
    except Exception:  # jaxlib not installed as a distribution: leave XLA alone
        return False
    if not jaxlib_version.startswith("0.10."):
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
    return True
