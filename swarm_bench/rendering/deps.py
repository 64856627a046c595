"""Lazy imports of the optional ``render`` extra (Pillow, imageio, imageio-ffmpeg), and a
warning filter for the child processes rendering starts."""

from __future__ import annotations

import contextlib
import importlib
import os
import warnings
from types import ModuleType

from swarm_bench.extras import install_hint

#: The Python modules each output format needs (stills in .svg/.pdf need only matplotlib,
#: a base dependency). :func:`check_output` imports them before any work starts.
FORMAT_MODULES: dict[str, tuple[str, ...]] = {
    ".mp4": ("imageio.v2", "imageio_ffmpeg", "PIL.Image"),
    ".gif": ("PIL.Image",),
    ".png": ("PIL.Image",),
    ".svg": (),
    ".pdf": (),
}


class MissingRenderDependency(ImportError):
    """An optional rendering package is not installed (the message names the fix)."""


def need(module: str, what: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingRenderDependency` naming ``what`` needs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingRenderDependency(
            f"{what} needs the Python package {module.split('.')[0]!r}, which is not installed; "
            f"install the render extra: {install_hint('render')}") from None


def check_output(path: str | os.PathLike, what: str = "render") -> str:
    """Fail fast: the lower-case extension of ``path`` once every package that writing it
    needs imports; ``ValueError`` for an unknown extension, :class:`MissingRenderDependency`
    (naming the pip command) for a missing package. Called before the rollout, so a
    missing writer costs a second, not the whole rollout and drawing."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in FORMAT_MODULES:
        raise ValueError(f"cannot write {os.fspath(path)!r}: the output must end in .mp4, .gif, .png, "
                         ".svg or .pdf (.mp4, .gif: a video of every frame; .png, .svg, .pdf: a still)")
    for module in FORMAT_MODULES[ext]:
        need(module, f"{what} to {ext}")
    return ext


@contextlib.contextmanager
def quiet_fork():
    """Silence JAX's warning about forking its threads, for children that exec at once
    (ffmpeg, the GL probe): fork + exec never runs JAX code in the child."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield
