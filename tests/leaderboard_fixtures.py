"""Synthetic boards and submissions for the leaderboard build/browser tests (no training).

Returns come from a seeded NumPy RNG; the board TOML is written into the test's tmp_path
and loaded with the real board loader.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from pathlib import Path

import numpy as np

from swarm_bench.leaderboard.board import Pin, content_digest, load_board, pin_toml, pins_digest

TASKS = (("catmouse-grid-v0", -20.0, 80.0), ("lumberjacks-grid-v0", -150.0, 50.0))
#: Every synthetic task's return_range (the board's tasks are fictitious: config hash 0123456789ab).
RETURN_RANGE = (-1e6, 1e6)
BOARD_NAME = "test-board"


def pin_of(folder: Path, tier: str) -> Pin:
    """The board pin of an already written submission folder (its files' current sha256)."""
    ver = folder / "verification.json"
    return Pin(folder.name, tier, hashlib.sha256((folder / "submission.json").read_bytes()).hexdigest(),
               hashlib.sha256(ver.read_bytes()).hexdigest() if ver.is_file() else None)


def write_board(root: Path, pins: tuple[Pin, ...] = ()) -> Path:
    """Write ``<root>/boards/test-board.toml`` (two tasks, fixed references, ``pins``); return its path."""
    lines = [f'name = "{BOARD_NAME}"', "version = 1", 'description = "Synthetic board for tests."',
             'metric = "team_return"', "min_seeds = 5", 'swarm_bench_versions = ["0.1.0"]',
             "[protocol]", "episodes_per_seed = 20", "eval_seed = 0", "verify_tolerance = 1e-3"]
    for tid, rnd, ref in TASKS:
        lines += ["[[tasks]]", f'id = "{tid}"', 'config_hash = "0123456789ab"', "env_steps = 300000",
                  f"return_range = {list(RETURN_RANGE)}",
                  "[tasks.reference]", f"random = {rnd}", f"reference = {ref}", 'reference_name = "ippo"']
    # The digest of version 1 is recorded, as on a real board (build refuses it otherwise).
    digest = content_digest(tomllib.loads("\n".join(lines) + "\n"))
    lines.insert(0, f'pins_digest = "{pins_digest(tuple(pins))}"')  # as a real board records its pins
    lines += [pin_toml(p) for p in pins]
    lines += ["[[versions]]", "version = 1", f'digest = "{digest}"']
    path = root / "boards" / f"{BOARD_NAME}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def load_test_board(root: Path, pins: tuple[Pin, ...] = ()):
    """:func:`write_board` then load it with :func:`swarm_bench.leaderboard.board.load_board`."""
    return load_board(write_board(root, pins))


def seed_returns(level: float, seed: int, n_seeds: int = 5, n_episodes: int = 20, spread: float = 0.05):
    """Per-task returns lists whose normalised seed means are about ``level`` (+ noise)."""
    rng = np.random.default_rng(seed)
    out = {}
    for tid, rnd, ref in TASKS:
        seeds = {}
        for k in range(n_seeds):
            mean = rnd + (ref - rnd) * (level + spread * rng.normal())
            seeds[str(k)] = [float(v) for v in np.round(mean + rng.normal(size=n_episodes), 6)]
        out[tid] = seeds
    return out


def submission(slug: str, name: str, per_task_seeds: dict, url: str = "https://github.com/example/method",
               description: str = "A synthetic method.", commit: str = "abcdef1",
               env_steps: int = 250000) -> dict:
    """A submission.json object following the spec."""
    return {
        "schema_version": 1,
        "board": BOARD_NAME,
        "method": {"name": name, "slug": slug, "description": description},
        "code": {"url": url, "commit": commit},
        "licence": "Apache-2.0",
        "swarm_bench_version": "0.1.0",
        "software": {"jax": "0.10.2", "jaxlib": "0.10.2"},
        "devices": "cpu: cpu (2 device(s))",
        "hyperparameters": {"lr": 0.0003},
        "results": {
            tid: {"config_hash": "0123456789ab", "env_steps": env_steps, "wall_clock_s": 10.0,
                  "eval": {"episodes": 20, "eval_seed": 0},
                  "seeds": {k: {"returns": v} for k, v in seeds.items()}}
            for tid, seeds in per_task_seeds.items()
        },
    }


def write_submission(subs_dir: Path, folder: str, obj: dict, verification_status: str | None = None,
                     sha_override: str | None = None) -> Path:
    """Write ``<subs_dir>/<folder>/submission.json`` (+ a verification.json when asked)."""
    d = subs_dir / folder
    d.mkdir(parents=True, exist_ok=True)
    raw = json.dumps(obj, indent=1).encode("utf-8")
    (d / "submission.json").write_bytes(raw)
    if verification_status is not None:
        v = {"format": "swarm-bench-verification-v1",
             "submission_sha256": sha_override or hashlib.sha256(raw).hexdigest(),
             "status": verification_status, "tasks": {}, "flags": []}
        (d / "verification.json").write_text(json.dumps(v), encoding="utf-8")
    return d


XSS_NAME = "<img src=x onerror=alert(1)>"


def standard_site(root: Path) -> tuple[Path, Path, dict[str, float]]:
    """Board + four ranked submissions (one baseline, three verified, one of them XSS-named).

    Every entry is pinned in the board (the tier comes from the pins, never from the
    folder). Returns ``(board_path, submissions_dir, {folder: level})``.
    """
    baseline = "20260101_base"
    subs = root / "submissions"
    levels = {baseline: 1.0, "20260102_strong": 1.6, "20260103_weak": -0.3, "20260104_xss": 0.6}
    base = write_submission(subs, baseline, submission("base", "Base line", seed_returns(1.0, 1)))
    strong = write_submission(subs, "20260102_strong",
                              submission("strong", "Strong", seed_returns(1.6, 2), env_steps=300000),
                              verification_status="verified")
    # 4500 steps per task -> 9000 per seed: sorts first numerically, last as text ("9000" > "600000").
    weak = write_submission(subs, "20260103_weak",
                            submission("weak", "Weak", seed_returns(-0.3, 3), env_steps=4500),
                            verification_status="verified")
    xss = write_submission(subs, "20260104_xss", submission("xss", XSS_NAME, seed_returns(0.6, 4),
                                                            url="javascript:alert(1)",
                                                            description='"><script>alert(2)</script>'),
                           verification_status="verified")
    board_path = write_board(root, pins=(pin_of(base, "baseline"), pin_of(strong, "verified"),
                                         pin_of(weak, "verified"), pin_of(xss, "verified")))
    return board_path, subs, levels
