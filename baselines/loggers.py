"""Experiment loggers for ``swarm-bench train --logger csv|tensorboard|wandb``.

The run directory's own files (``metrics.jsonl``, ``eval_history.jsonl``, ``eval.json``)
are always written; these loggers mirror the same numbers into the tools researchers
already use. Each receives, per chunk of updates, the training scalars (mean over seeds
and, for the team return, each seed), per evaluation the evaluation metrics, and the
rollout video when ``--video`` rendered one.

Tags are ``train/<metric>``, ``train/<metric>/seed_<s>``, ``eval/<metric>`` and
``video/rollout``; the step is the number of env steps per seed. TensorBoard needs
the ``tensorboard`` extra (tensorboardX: no TensorFlow) and Weights & Biases the ``wandb``
extra (from a clone: ``pip install '.[tensorboard,wandb]'``; the error names the packages);
``WANDB_MODE=offline`` logs without an account.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from swarm_bench.core.io import atomic_write_text
from swarm_bench.extras import install_hint

#: Logger names accepted by ``--logger``.
LOGGERS = ("csv", "tensorboard", "wandb")


class Logger(Protocol):
    """What the training driver calls; every method is cheap and host-side."""

    def scalars(self, step: int, values: Mapping[str, float]) -> None:
        """Record ``{tag: value}`` at ``step`` (env steps per seed)."""

    def video(self, step: int, path: Path) -> None:
        """Record the rollout video/GIF at ``path`` (written by ``--video``)."""

    def close(self) -> None:
        """Flush and release files or processes."""


def _finite(values: Mapping[str, Any]) -> dict[str, float]:
    return {k: float(v) for k, v in values.items() if v is not None and math.isfinite(float(v))}


class CSVLogger:
    """``scalars.csv`` in the run directory, one ``step,tag,value`` row per number.

    The long format takes any set of tags (evaluation rows come at other steps than
    training rows). The file is rewritten atomically on every call, so an interrupted run
    never leaves a torn row; a resumed run first drops rows past the resume step.
    """

    def __init__(self, run_dir: Path, resume_step: int | None = None):
        self.path = Path(run_dir) / "scalars.csv"
        self.rows: list[tuple[int, str, float]] = []
        if resume_step is not None and self.path.is_file():
            with open(self.path, newline="", encoding="utf-8") as fh:
                for row in csv.DictReader(fh):
                    if int(row["step"]) <= resume_step:
                        self.rows.append((int(row["step"]), row["tag"], float(row["value"])))

    def scalars(self, step: int, values: Mapping[str, float]) -> None:
        self.rows += [(int(step), tag, v) for tag, v in _finite(values).items()]
        self._write()

    def video(self, step: int, path: Path) -> None:
        """CSV holds numbers only; the video stays in the run directory."""

    def _write(self) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["step", "tag", "value"])
        w.writerows(self.rows)
        atomic_write_text(self.path, buf.getvalue())

    def close(self) -> None:
        self._write()


class TensorBoardLogger:
    """TensorBoard event files under ``<run_dir>/tensorboard`` (tensorboardX, no TensorFlow).

    Videos are logged as animated GIF image summaries, which TensorBoard's image plugin
    plays; that avoids moviepy, which tensorboardX's ``add_video`` would need.
    """

    def __init__(self, run_dir: Path, resume_step: int | None = None):
        try:
            from tensorboardX import SummaryWriter
        except ImportError as exc:
            raise ValueError("--logger tensorboard needs tensorboardX: "
                             f"{install_hint('tensorboard')}") from exc
        # purge_step: on resume, TensorBoard hides what the interrupted run logged after it.
        self.writer = SummaryWriter(logdir=str(Path(run_dir) / "tensorboard"),
                                    purge_step=None if resume_step is None else resume_step + 1)

    def scalars(self, step: int, values: Mapping[str, float]) -> None:
        for tag, v in _finite(values).items():
            self.writer.add_scalar(tag, v, global_step=int(step))
        self.writer.flush()

    def video(self, step: int, path: Path) -> None:
        from tensorboardX.proto.summary_pb2 import Summary

        gif = _as_gif(Path(path))
        if gif is None:
            return
        data, (h, w) = gif
        image = Summary.Image(height=h, width=w, colorspace=3, encoded_image_string=data)
        self.writer._get_file_writer().add_summary(
            Summary(value=[Summary.Value(tag="video/rollout", image=image)]), int(step))
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


def _as_gif(path: Path) -> tuple[bytes, tuple[int, int]] | None:
    """GIF bytes and ``(height, width)`` of a GIF or MP4 at ``path`` (None if unreadable)."""
    try:
        from PIL import Image
    except ImportError:
        return None
    if path.suffix.lower() == ".gif":
        with Image.open(path) as im:
            return path.read_bytes(), (im.height, im.width)
    try:
        import imageio.v3 as iio
    except ImportError:
        return None
    frames = [Image.fromarray(f) for f in iio.imread(path)]
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=100, loop=0)
    return buf.getvalue(), (frames[0].height, frames[0].width)


class WandbLogger:
    """A Weights & Biases run named after the run directory, resumable across ``--resume``.

    The W&B run id is derived from the run directory's absolute path, so a resumed run
    continues the same W&B run. Files go under ``<run_dir>/wandb``. Project:
    ``$WANDB_PROJECT`` (default ``swarm-bench``); ``WANDB_MODE=offline`` needs no account.
    """

    def __init__(self, run_dir: Path, run_cfg: Mapping[str, Any], resume_step: int | None = None):
        try:
            import wandb
        except ImportError as exc:
            raise ValueError(f"--logger wandb needs wandb: {install_hint('wandb')}") from exc
        self.wandb = wandb
        run_dir = Path(run_dir).resolve()
        run_id = hashlib.sha256(str(run_dir).encode()).hexdigest()[:16]
        self.run = wandb.init(project=os.environ.get("WANDB_PROJECT", "swarm-bench"), dir=str(run_dir),
                              name=run_dir.name, id=run_id, resume="allow", config=dict(run_cfg),
                              reinit="finish_previous")

    def scalars(self, step: int, values: Mapping[str, float]) -> None:
        self.run.log({**_finite(values), "env_steps": int(step)})

    def video(self, step: int, path: Path) -> None:
        self.run.log({"video/rollout": self.wandb.Video(str(path)), "env_steps": int(step)})

    def close(self) -> None:
        self.run.finish()


class Loggers:
    """Fan-out to every logger chosen with ``--logger`` (none: every call is a no-op)."""

    def __init__(self, loggers: Sequence[Logger]):
        self.loggers = list(loggers)

    def scalars(self, step: int, values: Mapping[str, float]) -> None:
        for lg in self.loggers:
            lg.scalars(step, values)

    def video(self, step: int, path: Path) -> None:
        for lg in self.loggers:
            lg.video(step, path)

    def close(self) -> None:
        for lg in self.loggers:
            lg.close()


def make_loggers(names: Sequence[str], run_dir: Path, run_cfg: Mapping[str, Any],
                 resume_step: int | None = None) -> Loggers:
    """The loggers named in ``names`` (from ``LOGGERS``) for ``run_dir``.

    ``resume_step``: env steps per seed the run resumes from (None for a new run).
    Raises ``ValueError`` naming the fix for an unknown name or a missing package.
    """
    out: list[Logger] = []
    for name in dict.fromkeys(names):  # each once, in the order given
        if name == "csv":
            out.append(CSVLogger(run_dir, resume_step))
        elif name == "tensorboard":
            out.append(TensorBoardLogger(run_dir, resume_step))
        elif name == "wandb":
            out.append(WandbLogger(run_dir, run_cfg, resume_step))
        else:
            raise ValueError(f"unknown logger {name!r}; choose from {', '.join(LOGGERS)}")
    return Loggers(out)


def train_scalars(row: Mapping[str, Any]) -> dict[str, float]:
    """Tags of one ``metrics.jsonl`` row: ``train/<m>`` (mean over seeds), per-seed team return.

    ``row`` holds per-seed lists (None where undefined, e.g. no episode ended in the chunk)
    and the scalars ``steps_per_s`` and ``time_s``.
    """
    out: dict[str, float] = {}
    for key, v in row.items():
        if key in ("update", "env_steps"):
            continue
        if isinstance(v, list):
            vals = [x for x in v if x is not None]
            if vals:
                out[f"train/{key}"] = sum(vals) / len(vals)
            if key == "team_return":
                out.update({f"train/team_return/seed_{i}": x for i, x in enumerate(v) if x is not None})
        elif v is not None:
            out[f"train/{key}"] = float(v)
    return out


def eval_scalars(per_seed: Mapping[int, Mapping[str, Sequence[float]]]) -> dict[str, float]:
    """``eval/<metric>``: mean over seeds of each seed's mean over evaluation episodes."""
    names = sorted({m for res in per_seed.values() for m in res})
    out = {}
    for m in names:
        means = [sum(res[m]) / len(res[m]) for res in per_seed.values() if len(res.get(m, ())) > 0]
        if means:
            out[f"eval/{m}"] = sum(means) / len(means)
    return out
