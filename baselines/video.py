"""``train --video``: one episode of a run's final policy written into the run directory."""

from __future__ import annotations

import os
from pathlib import Path

#: File :func:`write_run_video` writes into the run directory (``train --video``).
VIDEO_NAME = "rollout.mp4"


def write_run_video(run_dir: str | os.PathLike, log=print) -> Path:
    """One episode of ``run_dir``'s final policy (first seed) as ``run_dir/rollout.mp4``; returns the path.

    Only the writing process writes (several hosts: process 0). ``ValueError`` with the
    fix when the render extra or an OpenGL backend is missing.
    """
    from swarm_bench.baselines import load_policy
    from swarm_bench.baselines.parallel import is_writer
    from swarm_bench.rendering.deps import MissingRenderDependency
    from swarm_bench.rendering.episodes import render_episodes
    from swarm_bench.rendering.gl import NoGLBackend

    run_dir = Path(run_dir)
    out = run_dir / VIDEO_NAME
    if not is_writer():  # several hosts: process 0 writes run files
        return out
    policy = load_policy(run_dir)
    try:
        info = render_episodes(policy.env, policy.act_fn, policy.params, str(out))
    except (MissingRenderDependency, NoGLBackend) as exc:
        raise ValueError(f"training finished ({run_dir} is complete) but --video failed: {exc}") from None
    log(f"video: {out} ({info['frames']} frames, seed {policy.seed})")
    return out
