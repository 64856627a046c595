"""An OpenGL context for MuJoCo's offscreen renderer, with the backend chosen automatically.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and PyOpenGL fixes
its platform on its first import too, so a backend that failed cannot be swapped for
another in the same process. :func:`backend` therefore probes candidates in a child
process (about a second, once per process) and only then imports the winner here:

- ``MUJOCO_GL`` set (``egl``, ``osmesa`` or ``glfw``): that backend only, not probed;
- unset: ``egl`` (GPU or Mesa's software EGL), then ``osmesa`` (software), then ``glfw``
  when a display is present; the winner is written to ``MUJOCO_GL`` of this process, so
  child processes and a later ``import mujoco`` use it too.

When none works, :class:`NoGLBackend` (a ``RuntimeError``) says in one line what was
tried and which package to install.
"""

from __future__ import annotations

import functools
import importlib
import os
import subprocess
import sys

from swarm_bench.rendering.deps import quiet_fork

#: Backends tried when ``MUJOCO_GL`` is unset, in order.
AUTO_ORDER = ("egl", "osmesa")
#: What to install (Debian/Ubuntu) for each backend.
FIX = {
    "egl": "apt-get install libegl1 libgl1-mesa-dri",
    "osmesa": "apt-get install libosmesa6",
    "glfw": "a display (DISPLAY or WAYLAND_DISPLAY) and apt-get install libglfw3",
}

_PROBE = (
    "import importlib, sys\n"
    "m = importlib.import_module('mujoco.' + sys.argv[1])\n"
    "c = m.GLContext(16, 16); c.make_current(); c.free()\n"
)


class NoGLBackend(RuntimeError):
    """No OpenGL backend works for MuJoCo's offscreen renderer (message names the fix)."""


def has_display() -> bool:
    """True when an X11 or Wayland display is advertised (``DISPLAY``/``WAYLAND_DISPLAY``)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _candidates() -> tuple[str, ...]:
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        if chosen not in FIX:
            raise NoGLBackend(f"MUJOCO_GL={chosen!r} is not an offscreen backend swarm-bench can use; "
                              "unset it or set MUJOCO_GL=egl or MUJOCO_GL=osmesa")
        return (chosen,)
    return AUTO_ORDER + (("glfw",) if has_display() else ())


def _probe(name: str) -> str | None:
    """``None`` when backend ``name`` creates a context in a child process, else the reason."""
    env = dict(os.environ, MUJOCO_GL=name)
    env.pop("PYOPENGL_PLATFORM", None)  # each mujoco backend sets the platform it needs
    try:
        with quiet_fork():
            out = subprocess.run([sys.executable, "-c", _PROBE, name], env=env, capture_output=True,
                                 text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if out.returncode == 0:
        return None
    lines = [ln.strip() for ln in out.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {out.returncode}"


@functools.lru_cache(maxsize=1)
def backend() -> str:
    """Name of the working backend (``"egl"``, ``"osmesa"`` or ``"glfw"``), probed once.

    Raises :class:`NoGLBackend` naming every tried backend, why it failed and the fix.
    """
    names = _candidates()
    if len(names) == 1 and os.environ.get("MUJOCO_GL"):
        return names[0]  # the user chose: no probe; context() reports a failure with the fix
    reasons = []
    for name in names:
        why = _probe(name)
        if why is None:
            os.environ.setdefault("MUJOCO_GL", name)
            return name
        reasons.append(f"{name} ({why[:160]})")
    fixes = "; or ".join(f"{FIX[n]} for {n}" for n in names)
    raise NoGLBackend(f"no OpenGL backend for MuJoCo's offscreen renderer works here: tried "
                      f"{', '.join(reasons)}. Fix: {fixes} (then optionally set MUJOCO_GL)")


def context(width: int, height: int):
    """A current MuJoCo ``GLContext`` of at least ``width`` x ``height`` pixels.

    The caller keeps it alive while rendering and calls ``.free()`` when done.
    """
    name = backend()
    try:
        ctx = importlib.import_module(f"mujoco.{name}").GLContext(width, height)
        ctx.make_current()
    except Exception as exc:
        why = str(exc).strip().splitlines()[-1][:200] if str(exc).strip() else type(exc).__name__
        raise NoGLBackend(f"MuJoCo cannot open an OpenGL context with MUJOCO_GL={name} ({why}). Fix: "
                          f"{FIX[name]}, or unset MUJOCO_GL to let swarm-bench try "
                          f"{' then '.join(AUTO_ORDER)}") from None
    return ctx
