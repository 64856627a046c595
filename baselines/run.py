"""Run directories, in one import: what ``swarm-bench train`` writes and how a trained policy is
loaded and evaluated.

Each concept has its own module; this one re-exports their public names so that
``from swarm_bench.baselines.run import ...`` (docs, experiments, the leaderboard) keeps
working:

- :mod:`.run_dir`: the directory's layout, ``config.json`` (:func:`read_run_config`,
  :func:`make_run_config`) and its lock (:func:`run_lock`, :func:`check_new_run_dir`);
- :mod:`.checkpoint`: checkpoint files and the run identity stored in each
  (:func:`checkpoint_meta`, :func:`check_checkpoint`);
- :mod:`.create_run`: a new run (:func:`prepare_run`, :func:`new_run`,
  :func:`split_overrides`; the task resolved once into a :class:`ResolvedTask`);
- :mod:`.loading`: the env and setup rebuilt from ``config.json`` and the newest
  checkpoint's parameters (:func:`build_from_config`, :func:`load_run`, :func:`load_policy`);
- :mod:`.transfer`: the policy at other task settings (:func:`load_policy_at`);
- :mod:`.run_eval`: evaluating a run (:func:`run_evaluator`, :func:`evaluate_run_dir`,
  :func:`write_run_eval`); where its ``eval.json`` goes is :mod:`swarm_bench.evaluation`'s;
- :mod:`.video`: ``train --video`` (:func:`write_run_video`).
"""

from __future__ import annotations

from swarm_bench.baselines.checkpoint import check_checkpoint, checkpoint_meta, config_digest
from swarm_bench.baselines.create_run import (
    ResolvedTask,
    default_total_steps,
    new_run,
    prepare_run,
    resolve_task,
    split_overrides,
)
from swarm_bench.baselines.loading import (
    build_from_config,
    load_policy,
    load_run,
    make_act_fn,
    seed_slice,
    state_template,
)
from swarm_bench.baselines.run_dir import (
    LOCK_NAME,
    RUN_FORMAT,
    check_new_run_dir,
    device_description,
    make_run_config,
    read_run_config,
    run_lock,
    versions,
)
from swarm_bench.baselines.run_eval import evaluate_run_dir, run_evaluator, write_run_eval
from swarm_bench.baselines.transfer import load_policy_at, typed_overrides
from swarm_bench.baselines.video import VIDEO_NAME, write_run_video

__all__ = ["LOCK_NAME", "RUN_FORMAT", "VIDEO_NAME", "ResolvedTask", "build_from_config",
           "check_checkpoint", "check_new_run_dir", "checkpoint_meta", "config_digest",
           "default_total_steps", "device_description", "evaluate_run_dir", "load_policy",
           "load_policy_at", "load_run", "make_act_fn", "make_run_config",
           "new_run", "prepare_run", "read_run_config", "resolve_task", "run_evaluator", "run_lock",
           "seed_slice", "split_overrides", "state_template", "typed_overrides", "versions",
           "write_run_eval", "write_run_video"]
