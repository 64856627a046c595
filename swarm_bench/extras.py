"""Install hints for swarm-bench's optional extras (``render``, ``tensorboard``, ``wandb``, ``warp``).

swarm-bench is not on the package index: it installs from a clone (or from a wheel built
from one, see docs/install.md), so ``pip install 'swarm-bench[render]'`` cannot be the
fix an error message names. The hint names the extra's own packages with the ranges
declared in ``pyproject.toml`` (read from the installed metadata, so they never disagree),
which pip installs into any environment whichever way swarm-bench itself came in.
"""

from __future__ import annotations

import importlib.metadata as md
import re

#: What the hint says when the package metadata cannot be read (a bare source tree).
_FALLBACK = "pip install '.[{extra}]' (from your swarm-bench clone)"


def extra_requirements(extra: str) -> list[str]:
    """The requirement strings (``name>=a,<b``) of swarm-bench's optional ``extra``, in
    pyproject.toml's order; ``[]`` when the metadata is missing or the extra is unknown."""
    try:
        reqs = md.requires("swarm-bench") or []
    except md.PackageNotFoundError:
        return []
    wanted = re.compile(rf"""\bextra\s*==\s*["']{re.escape(extra)}["']""")
    out = []
    for line in reqs:  # 'imageio<2.39,>=2.31; extra == "render"' (PEP 508, as metadata writes it)
        spec, _, marker = line.partition(";")
        spec = spec.strip()
        if not wanted.search(marker) or re.match(r"swarm[-_.]bench\b", spec, re.I):
            continue  # another extra, a base dependency, or dev's self-reference
        out.append(spec.replace(" ", ""))
    return out


def install_hint(extra: str) -> str:
    """The one-line pip command that installs swarm-bench's optional ``extra`` here, e.g.
    ``pip install 'imageio<2.39,>=2.31' 'imageio-ffmpeg<0.9,>=0.5' 'pillow<14,>=10'``."""
    reqs = extra_requirements(extra)
    if not reqs:
        return _FALLBACK.format(extra=extra)
    return "pip install " + " ".join(f"'{r}'" for r in reqs)
