"""Rendering: frames of any task, videos of policies, pictures of beliefs.

    import swarm_bench
    from swarm_bench.rendering import write_video
    frames = swarm_bench.render(env, states)     # [T, H, W, 3] uint8 (= rendering.render)
    write_video("episode.mp4", frames)           # .mp4, .gif or .png (strip)

- :func:`render` (:mod:`.frames`): one state or a stacked trajectory of any task;
  catmouse-continuous is drawn by MuJoCo's offscreen renderer (:mod:`.arena`, GL
  backend chosen by :mod:`.gl`), grids by Pillow (:mod:`.grid`); belief-wrapped envs
  get a panel of one agent's belief (:mod:`.belief`).
- :func:`rollout` (:mod:`.rollout`): play episodes of a policy and keep every state.
- :func:`write_video` / :func:`read_video` (:mod:`.video`).

Pillow, imageio and imageio-ffmpeg are the ``render`` extra (in requirements/run.lock, or
``pip install '.[render]'`` from a clone); they are imported on first use, and
:func:`.deps.check_output` checks them before any work. See docs/rendering.md.
"""

from __future__ import annotations

from swarm_bench.rendering.frames import DEFAULT_SIZE, render
from swarm_bench.rendering.rollout import Trajectory, rollout
from swarm_bench.rendering.video import read_video, write_video

__all__ = ["render", "rollout", "Trajectory", "write_video", "read_video", "DEFAULT_SIZE"]
