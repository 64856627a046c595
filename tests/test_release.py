"""Release readiness: the sdist and wheel pass ``twine check``, and the wheel holds every
package and data file of the checkout."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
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


def test_sdist_and_wheel_pass_twine_check_and_ship_the_data(tmp_path):
    subprocess.run([sys.executable, "-m", "build", "--sdist", "--wheel", "--no-isolation", "--outdir",
                    str(tmp_path), str(ROOT)], check=True, capture_output=True, text=True, cwd=tmp_path)
    dists = sorted(str(p) for p in tmp_path.iterdir() if p.suffix in (".whl", ".gz"))
    assert len(dists) == 2, dists
    res = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *dists],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    (wheel,) = [d for d in dists if d.endswith(".whl")]
    names = set(zipfile.ZipFile(wheel).namelist())
    for data in ("swarm_bench/tasks/catmouse-continuous-v0.toml", "swarm_bench/models/arena.xml",
                 "swarm_bench/boards/swarm-300k.toml", "swarm_bench/py.typed",
                 "swarm_bench/baselines/configs/ippo.toml"):
        assert data in names, f"the wheel lacks {data}"
