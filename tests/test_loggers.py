"""``swarm-bench train --logger csv|tensorboard|wandb``: the same numbers as metrics.jsonl,
read back from each tool's own files."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from PIL import Image
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from swarm_bench import cli
from swarm_bench.baselines.loggers import CSVLogger, TensorBoardLogger, make_loggers

TINY = ["num_envs=8", "num_steps=8", "num_minibatches=2", "update_epochs=1", "hidden_size=16",
        "chunk_updates=2"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A tiny run logged to all three tools (W&B offline, no account)."""
    root = tmp_path_factory.mktemp("logged")
    mp = pytest.MonkeyPatch()
    mp.setenv("WANDB_MODE", "offline")
    mp.setenv("WANDB_SILENT", "true")
    mp.setenv("WANDB_DIR", str(root))
    out = root / "run"
    try:
        assert cli.main(["train", "catmouse-grid", *TINY, "--steps", str(8 * 64), "--eval-every", "256",
                         "--eval-episodes", "4", "--no-progress", "--out", str(out),
                         "--logger", "csv,tensorboard", "--logger", "wandb"]) == 0
    finally:
        mp.undo()
    return out


def _jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def _csv(path):
    with open(path, newline="") as fh:
        return [(int(r["step"]), r["tag"], float(r["value"])) for r in csv.DictReader(fh)]


def test_csv_holds_the_training_and_evaluation_numbers(run):
    rows = _csv(run / "scalars.csv")
    metrics = _jsonl(run / "metrics.jsonl")
    ret = {s: v for s, t, v in rows if t == "train/team_return"}
    want = {m["env_steps"]: np.mean([x for x in m["team_return"] if x is not None])
            for m in metrics if any(x is not None for x in m["team_return"])}
    assert ret.keys() == want.keys() and len(ret) >= 2
    np.testing.assert_allclose([ret[k] for k in sorted(ret)], [want[k] for k in sorted(want)], rtol=1e-6)
    losses = {s for s, t, _ in rows if t == "train/loss"}
    assert losses == {m["env_steps"] for m in metrics}
    # Per-term reward components (catmouse-grid: the step cost and catches) add up to the
    # team reward per step, chunk by chunk.
    by = {}
    for s, t, v in rows:
        by.setdefault(s, {})[t] = v
    for _s, tags in by.items():
        if "train/reward_per_step" not in tags:
            continue
        terms = {t: v for t, v in tags.items() if t.startswith("train/reward_per_step/")}
        assert set(terms) == {"train/reward_per_step/step_cost", "train/reward_per_step/catch"}
        np.testing.assert_allclose(sum(terms.values()), tags["train/reward_per_step"], rtol=1e-5)
        assert terms["train/reward_per_step/step_cost"] == pytest.approx(-1.0 * 2)  # 2 cats pay -1 each
    evals = {s: v for s, t, v in rows if t == "eval/team_return"}
    history = _jsonl(run / "eval_history.jsonl")
    assert sorted(evals) == sorted({h["step"] for h in history})
    last = max(evals)
    np.testing.assert_allclose(evals[last], np.mean([np.mean(h["metrics"]["team_return"])
                                                     for h in history if h["step"] == last]), rtol=1e-6)


def test_tensorboard_event_file_reads_back_the_same_scalars(run):
    acc = EventAccumulator(str(run / "tensorboard"))
    acc.Reload()
    tags = acc.Tags()["scalars"]
    assert {"train/team_return", "train/loss", "eval/team_return", "train/steps_per_s"} <= set(tags)
    rows = _csv(run / "scalars.csv")
    for tag in ("train/loss", "eval/team_return"):
        tb = [(e.step, e.value) for e in acc.Scalars(tag)]
        want = [(s, v) for s, t, v in rows if t == tag]
        assert [s for s, _ in tb] == [s for s, _ in want]
        np.testing.assert_allclose([v for _, v in tb], [v for _, v in want], rtol=1e-6)


def test_wandb_offline_run_is_written(run, tmp_path):
    runs = list((run / "wandb").glob("offline-run-*/run-*.wandb"))
    assert len(runs) == 1 and runs[0].stat().st_size > 0


def test_videos_become_animated_tensorboard_images(tmp_path):
    frames = [Image.fromarray(np.full((12, 16, 3), 40 * i, np.uint8)) for i in range(3)]
    gif = tmp_path / "rollout.gif"
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=100, loop=0)
    lg = TensorBoardLogger(tmp_path / "r")
    lg.video(512, gif)
    lg.close()
    acc = EventAccumulator(str(tmp_path / "r" / "tensorboard"))
    acc.Reload()
    (img,) = acc.Images("video/rollout")
    assert img.step == 512 and (img.height, img.width) == (12, 16)
    with Image.open(io.BytesIO(img.encoded_image_string)) as back:
        assert back.format == "GIF" and back.n_frames == 3


def test_csv_logger_resumes_without_the_rows_past_the_checkpoint(tmp_path):
    lg = CSVLogger(tmp_path)
    for step in (64, 128, 192):
        lg.scalars(step, {"train/loss": step / 64, "train/undefined": float("nan")})
    again = CSVLogger(tmp_path, resume_step=128)
    again.scalars(192, {"train/loss": 9.0})
    assert _csv(tmp_path / "scalars.csv") == [(64, "train/loss", 1.0), (128, "train/loss", 2.0),
                                              (192, "train/loss", 9.0)]


def test_unknown_logger_is_one_clear_error(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown logger 'mlflow'; choose from csv, tensorboard, wandb"):
        make_loggers(["mlflow"], tmp_path, {})
    assert cli.main(["train", "catmouse-grid", "--logger", "tb", "--out", str(tmp_path / "x")]) == 2
    assert "unknown --logger 'tb'" in capsys.readouterr().err


def test_tensorboard_extra_gives_the_tensorboard_command():
    """docs/usage.md says: pip install '.[tensorboard,wandb]' (from the clone), then run
    'tensorboard --logdir'."""
    import re
    import tomllib
    from pathlib import Path

    from packaging.requirements import Requirement

    root = Path(__file__).resolve().parents[1]
    extra = tomllib.loads((root / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    reqs = {Requirement(r).name.lower(): Requirement(r) for r in extra["tensorboard"]}
    assert {"tensorboardx", "tensorboard"} <= set(reqs)
    lock = (root / "requirements" / "dev.lock").read_text()
    locked = re.search(r"^tensorboard==([0-9.]+) \\", lock, re.M).group(1)
    assert locked in reqs["tensorboard"].specifier
    assert "tensorboard --logdir" in (root / "docs" / "usage.md").read_text()
