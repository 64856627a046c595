"""Lazy imports of the optional ``render`` extra (Pillow, imageio, imageio-ffmpeg)."""

from __future__ import annotations

import importlib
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
