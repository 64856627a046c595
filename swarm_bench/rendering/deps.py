"""Lazy imports of the optional ``render`` extra (Pillow, imageio, imageio-ffmpeg), and a
warning filter for the child processes rendering starts."""

from __future__ import annotations

import contextlib
import importlib
import warnings
from types import ModuleType

_INSTALL = "pip install 'swarm-bench[render]'"


class MissingRenderDependency(ImportError):
    """An optional rendering package is not installed (the message names the fix)."""


def need(module: str, what: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingRenderDependency` naming ``what`` needs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingRenderDependency(
            f"{what} needs the Python package {module.split('.')[0]!r}, which is not installed; "
            f"run: {_INSTALL}") from None


@contextlib.contextmanager
def quiet_fork():
    """Silence JAX's warning about forking its threads, for children that exec at once
    (ffmpeg, the GL probe): fork + exec never runs JAX code in the child."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        yield
