"""Gymnasium's ``RecordVideo``, writing MP4s through swarm-bench's writer instead of moviepy.

Gymnasium's own wrapper refuses to start without moviepy, which swarm-bench does not
install. This subclass keeps its whole behaviour (episode/step triggers, video length,
file names ``<name_prefix>-episode-<i>.mp4`` in ``video_folder``) and only replaces how a
finished recording is encoded (:func:`~swarm_bench.rendering.video.write_video`, imageio's
bundled ffmpeg)::

    env = gymnasium.make("swarm_bench/CatMouseGrid-v0", render_mode="rgb_array")
    env = RecordVideo(env, "videos", episode_trigger=lambda i: i == 0)
"""

from __future__ import annotations

import gc
import os

import numpy as np
from gymnasium import error, logger
from gymnasium.wrappers import RecordVideo as _GymRecordVideo

from swarm_bench.rendering.video import write_video


class RecordVideo(_GymRecordVideo):
    """``gymnasium.wrappers.RecordVideo`` without moviepy; same arguments and files."""

    def __init__(self, env, video_folder: str, **kwargs):
        try:
            super().__init__(env, video_folder, **kwargs)
        except error.DependencyNotInstalled:
            # Gymnasium's moviepy check is the last statement of its __init__: everything
            # the wrapper needs is set by then. Anything missing means that changed.
            if not all(hasattr(self, a) for a in ("episode_id", "recorded_frames", "frames_per_sec")):
                raise

    def stop_recording(self):
        """Encode the frames recorded so far into ``<video_folder>/<name>.mp4``."""
        assert self.recording, "stop_recording was called, but no recording was started"
        if self.recorded_frames:
            path = os.path.join(self.video_folder, f"{self._video_name}.mp4")
            write_video(path, np.stack(self.recorded_frames), fps=self.frames_per_sec)
        else:
            logger.warn("Ignored saving a video as there were zero frames to save.")
        self.recorded_frames = []
        self.recording = False
        self._video_name = None
        if self.gc_trigger and self.gc_trigger(self.episode_id):
            gc.collect()
