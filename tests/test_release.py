"""Release readiness: every package of the checkout is listed for the wheel (the sdist and
wheel builds and ``twine check`` are in tests/test_wheel_install.py, beside the other
build from the checkout: two builds in parallel test workers would share build/)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _listed_packages() -> set[str]:
    return set(PYPROJECT["tool"]["setuptools"]["packages"])


def test_every_python_package_of_the_checkout_is_listed_for_the_wheel():
    # The package list is explicit (tasks/, models/, baselines/ and leaderboard/boards are
    # mapped into swarm_bench.*): a new sub-package missing from it would be absent from
    # the wheel and only an installed user would notice.
    mapped = {v: k for k, v in PYPROJECT["tool"]["setuptools"]["package-dir"].items()}
    found = set()
    for init in [*ROOT.glob("swarm_bench/**/__init__.py"), *ROOT.glob("baselines/**/__init__.py")]:
        rel = init.parent.relative_to(ROOT).as_posix()
        top = rel.split("/")[0]
        dotted = (mapped.get(top, top) + rel[len(top):]).replace("/", ".")
        found.add(dotted)
    missing = found - _listed_packages()
    assert not missing, f"add {sorted(missing)} to [tool.setuptools] packages in pyproject.toml"
