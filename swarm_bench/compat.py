"""Importing single modules of packages whose ``__init__`` needs more than we have.

JaxMARL 0.2.0's package ``__init__`` files import every environment it ships (and
their dependencies: chex, matplotlib, ...); the few modules swarm-bench uses
(``multi_agent_env``, ``spaces``, the MPE tasks) need only JAX, Flax and jaxtyping.
:func:`import_skipping_inits` imports such a module with the ``__init__`` of every
package above it skipped.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import types


def import_skipping_inits(module: str, hint: str) -> types.ModuleType:
    """Import ``module`` (dotted name) without running its parent packages' ``__init__``.

    Parent packages not yet imported are stood in for by empty packages while
    ``module`` (and whatever it imports from the same tree) loads, and removed from
    ``sys.modules`` afterwards, so a later plain ``import`` of the real package still runs
    its ``__init__`` (and reuses the modules loaded here). If the real top-level package
    is already imported, this is a plain import.

    Args:
        module: e.g. ``"jaxmarl.environments.multi_agent_env"``.
        hint: one line telling how to install what is missing; the ``ImportError``
            raised when the package or one of the module's imports is missing starts
            with it.

    Returns:
        The imported module.
    """
    if module in sys.modules:
        return sys.modules[module]
    parts = module.split(".")
    try:
        spec = importlib.util.find_spec(parts[0])  # finds the package without executing it
    except (ImportError, ValueError):  # an import hook refused it / a broken sys.modules entry
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(f"{hint} (package {parts[0]!r} is not installed)")
    added = []
    try:
        if parts[0] not in sys.modules:
            root = list(spec.submodule_search_locations)[0]
            for i in range(1, len(parts)):
                name = ".".join(parts[:i])
                if name not in sys.modules:
                    placeholder = types.ModuleType(name)
                    placeholder.__path__ = [os.path.join(root, *parts[1:i])]
                    sys.modules[name] = placeholder
                    added.append(name)
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(f"{hint} (importing {module}: {exc})") from exc
    finally:
        for name in added:
            sys.modules.pop(name, None)
