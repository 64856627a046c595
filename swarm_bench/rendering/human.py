"""``render_mode="human"`` of the adapters: a live window, when there is a display.

catmouse-continuous opens MuJoCo's interactive viewer on a copy of the task's scene
(``mujoco.viewer.launch_passive``), grids a matplotlib window showing the frames of
:func:`~swarm_bench.rendering.render`. A window needs a GUI event loop, and pyplot is
matplotlib's public way to get one, so this module (and only this one) uses pyplot; it
never changes the user's backend. Without a display :func:`check_display` raises a
``ValueError`` saying so and what to use instead.
"""

from __future__ import annotations

import copy

import numpy as np

from swarm_bench.rendering.gl import has_display


def check_display() -> None:
    """``ValueError`` unless an X11/Wayland display is present (``DISPLAY``/``WAYLAND_DISPLAY``)."""
    if not has_display():
        raise ValueError("render_mode='human' needs a display, and there is none (DISPLAY and "
                         "WAYLAND_DISPLAY are unset); use render_mode='rgb_array' and write a video with "
                         "swarm_bench.rendering.write_video or 'swarm-bench render ... --out episode.mp4'")


class Window:
    """A live view of one env, updated by :meth:`show` (one per adapter instance)."""

    def __init__(self, env):
        check_display()
        self.env = env
        self.inner = getattr(env, "unwrapped", env)
        self._viewer = None
        self._fig = None

    def show(self, state) -> None:
        """Draw ``state`` (one env state) in the window, opening it on the first call."""
        if hasattr(self.inner, "mj_model"):
            self._show_mujoco(getattr(state, "inner", state))
        else:
            self._show_frame(state)

    def _show_mujoco(self, state) -> None:
        import mujoco
        import mujoco.viewer

        if self._viewer is None:
            self._model = copy.copy(self.inner.mj_model)
            self._data = mujoco.MjData(self._model)
            self._viewer = mujoco.viewer.launch_passive(self._model, self._data)
        with self._viewer.lock():
            self._data.qpos[:] = np.asarray(state.qpos)
            mujoco.mj_forward(self._model, self._data)
        self._viewer.sync()

    def _show_frame(self, state) -> None:
        import matplotlib.pyplot as plt

        from swarm_bench.rendering.frames import render

        frame = render(self.env, state)[0]
        if self._fig is None:
            self._fig, ax = plt.subplots(figsize=(frame.shape[1] / 100, frame.shape[0] / 100), dpi=100)
            ax.set_axis_off()
            self._image = ax.imshow(frame)
            self._fig.tight_layout(pad=0)
            plt.show(block=False)
        else:
            self._image.set_data(frame)
        self._fig.canvas.draw_idle()
        self._fig.canvas.flush_events()

    def close(self) -> None:
        """Close the window."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
