"""Where the shipped data (task configs, MJCF models) lives.

In a wheel, ``tasks/`` and ``models/`` are installed as the sub-packages
``swarm_bench.tasks`` and ``swarm_bench.models`` (see ``pyproject.toml``); in a source
checkout (editable install or plain ``PYTHONPATH``) they are the top-level folders
beside the package. Both layouts resolve through :func:`data_dir`.
"""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """Path of the shipped data folder ``name`` (``"tasks"`` or ``"models"``)."""
    for candidate in (_PKG / name, _PKG.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"swarm-bench data folder {name!r} not found next to {_PKG}; the installation is "
        "incomplete. Reinstall it from your clone: `pip install --force-reinstall --no-deps .`."
    )


def tasks_dir() -> Path:
    """Folder of the versioned task TOML files."""
    return data_dir("tasks")


def models_dir() -> Path:
    """Folder of the MJCF model parts."""
    return data_dir("models")
