"""The documentation site builds in strict mode, and strict mode really catches breakage."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MKDOCS = [sys.executable, "-m", "mkdocs", "build", "--strict"]


def _build(config: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*MKDOCS, "-f", str(config), "-d", str(out)], capture_output=True, text=True,
                          timeout=300, cwd=config.parent)


def test_docs_site_builds_strict_with_an_api_reference(tmp_path):
    res = _build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert res.returncode == 0, res.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    # The reference is generated from the docstrings, not hand-written.
    assert "swarm_bench.registry.make" in api and "Timestep" in api
    assert (tmp_path / "site" / "search" / "search_index.json").is_file()
    for page in ("install", "usage", "leaderboard", "performance", "tasks/catmouse-continuous", "gallery"):
        assert (tmp_path / "site" / page / "index.html").is_file(), page
    # The gallery shows one figure of each kind, and every one of them is in the site.
    gallery = (tmp_path / "site" / "gallery" / "index.html").read_text(encoding="utf-8")
    for name in ("experiment-curves", "experiment-aggregate", "learning-curve", "compare", "still-continuous",
                 "still-grid", "still-swarm"):
        assert f"img/gallery/{name}.png" in gallery, name
        for ext in ("png", "svg"):
            path = tmp_path / "site" / "img" / "gallery" / f"{name}.{ext}"
            assert path.stat().st_size > 1000, (name, ext)


def test_a_broken_link_or_an_unlisted_page_fails_the_build(tmp_path):
    for name in ("mkdocs.yml", "docs", "swarm_bench", "baselines"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)
    (tmp_path / "docs" / "index.md").write_text("# x\n\n[gone](no-such-page.md)\n", encoding="utf-8")
    res = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert res.returncode != 0 and "no-such-page.md" in res.stderr
    (tmp_path / "docs" / "index.md").write_text("# x\n", encoding="utf-8")
    (tmp_path / "docs" / "orphan.md").write_text("# not in the nav\n", encoding="utf-8")
    res = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert res.returncode != 0 and "orphan.md" in res.stderr
