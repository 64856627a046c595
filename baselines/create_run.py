"""Creating a run: what ``swarm-bench train TASK`` does before training.

The task id is resolved once (:func:`resolve_task`) into a :class:`ResolvedTask` that
is passed down: the override split, the env and ``config.json`` all read it, so
``registry.resolve`` runs once per new run.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jax

from swarm_bench.baselines.config import AlgoConfig, check_algo
from swarm_bench.baselines.run_dir import make_run_config
from swarm_bench.baselines.train import Setup, make_setup
from swarm_bench.registry import TaskSpec, make_resolved, resolve, resolved_config

#: Most seeds of one run: they train in one vmapped program, and each is a row of every array.
MAX_SEEDS = 1024


@dataclasses.dataclass(frozen=True)
class ResolvedTask:
    """A task id resolved once: its ``spec``, the typed ``overrides`` (``{"n_cats": 3}``, as
    given keys only) and the resolved config dataclass ``cfg`` (task file params + overrides)."""

    spec: TaskSpec
    overrides: dict[str, Any]
    cfg: Any

    @property
    def task_id(self) -> str:
        """The versioned id, e.g. ``"catmouse-grid-v0"``."""
        return self.spec.task_id

    def make(self, belief: bool = False):
        """The task env (belief-wrapped when ``belief``), as ``swarm_bench.make`` builds it."""
        return make_resolved(self.spec, self.cfg, belief)


def resolve_task(task: str | TaskSpec, overrides: dict[str, Any] | None = None) -> ResolvedTask:
    """Resolve a task id (or take a resolved spec) with its overrides; the task's
    ``ValueError`` for an unknown id, an unknown key or a bad value."""
    spec = task if isinstance(task, TaskSpec) else resolve(task)
    overrides = dict(overrides or {})
    cfg = resolved_config(spec, overrides)
    return ResolvedTask(spec, {k: getattr(cfg, k) for k in overrides}, cfg)


def default_total_steps() -> int:
    """Env steps per seed of a run that names none (``config.DEFAULT_STEPS_CPU`` on CPU, else
    ``config.DEFAULT_STEPS_ACCEL``)."""
    from swarm_bench.baselines.config import DEFAULT_STEPS_ACCEL, DEFAULT_STEPS_CPU

    return DEFAULT_STEPS_CPU if jax.default_backend() == "cpu" else DEFAULT_STEPS_ACCEL


def split_overrides(
    task: str | TaskSpec, items: dict[str, Any], algo: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Route ``key=value`` overrides to the task or the algorithm config: ``(task_ov, algo_ov)``.

    ``task`` is a task id or its resolved :class:`~swarm_bench.registry.TaskSpec`. A
    ``task.`` or ``algo.`` prefix says which; otherwise the key's owner decides. Raises
    ``ValueError`` listing both sets of valid keys when a key belongs to neither, or asking
    for a prefix when it belongs to both.
    """
    from swarm_bench.core.config import did_you_mean, valid_keys_message

    spec = task if isinstance(task, TaskSpec) else resolve(task)
    task_cls = type(spec.env_class().default_config())
    task_keys = {f.name for f in dataclasses.fields(task_cls)}
    algo_keys = {f.name for f in dataclasses.fields(AlgoConfig)}
    task_ov: dict[str, Any] = {}
    algo_ov: dict[str, Any] = {}
    for key, value in items.items():
        if key.startswith("task."):
            task_ov[key[5:]] = value
        elif key.startswith("algo."):
            algo_ov[key[5:]] = value
        elif key in task_keys and key in algo_keys:
            raise ValueError(f"override {key!r} names both a task and an algorithm parameter; "
                             f"write task.{key}=... or algo.{key}=...")
        elif key in task_keys:
            task_ov[key] = value
        elif key in algo_keys:
            algo_ov[key] = value
        else:
            from swarm_bench.baselines.config import algo_config

            # The defaults shown are the ones the override would replace: the task file's
            # params and the algorithm's own TOML defaults, not the config classes'.
            raise ValueError(
                f"unknown override {key!r}: neither a parameter of task {spec.task_id} nor of algorithm "
                f"{algo}.{did_you_mean(key, sorted(task_keys | algo_keys))}\nTask keys:\n"
                f"{valid_keys_message(resolved_config(spec, {}))}\n"
                f"Algorithm keys:\n{valid_keys_message(algo_config(algo))}"
            )
    return task_ov, algo_ov


def new_run(task: str | ResolvedTask, task_overrides: dict[str, Any] | None, algo: str,
            algo_overrides: dict[str, Any], seeds: list[int], total_steps: int, eval_every: int | None = None,
            eval_episodes: int = 100, placement: Any = None) -> tuple[dict[str, Any], Any, Setup]:
    """``(run_cfg, env, setup)`` of a new run, shared by ``swarm-bench train`` and experiments.

    ``task`` is a task id (resolved here with ``task_overrides``) or a
    :class:`ResolvedTask` (then ``task_overrides`` is None: it holds them). Validates the
    overrides (``ValueError`` naming the key), builds the (belief-wrapped where the
    algorithm needs it) task and the training :class:`Setup` for ``total_steps`` env
    steps per seed, optionally spread over ``placement`` (:func:`.train.with_placement`);
    ``eval_every`` defaults to about 10 evaluations. A run that cannot fit the device's
    memory is refused here (:func:`.memory.check_run_fits`), before anything is allocated.
    """
    from swarm_bench.baselines.config import ALGORITHMS, algo_config, task_defaults
    from swarm_bench.baselines.driver import default_eval_every
    from swarm_bench.baselines.train import with_placement

    check_algo(algo)
    if not 1 <= len(seeds) <= MAX_SEEDS:
        raise ValueError(f"a run trains 1 to {MAX_SEEDS} seeds at once, got {len(seeds)}; split the seeds "
                         "over several runs")
    if not isinstance(task, ResolvedTask):
        task = resolve_task(task, task_overrides)
    elif task_overrides:
        raise ValueError("new_run: a ResolvedTask holds its overrides; pass task_overrides=None")
    belief = ALGORITHMS[algo][2]
    env = task.make(belief)
    cfg = algo_config(algo, {**task_defaults(env), **algo_overrides})  # e.g. no agent id on swarms
    setup = make_setup(env, algo, cfg, total_steps)
    if placement is not None:
        setup = with_placement(setup, placement)
    from swarm_bench.baselines.memory import check_run_fits

    check_run_fits(setup, len(seeds))  # before anything is allocated or compiled
    eval_every = eval_every or default_eval_every(total_steps)
    run_cfg = make_run_config(task, algo, cfg, seeds, total_steps, eval_every, eval_episodes, belief, setup)
    return run_cfg, env, setup


def prepare_run(task: str, overrides: dict[str, Any], algo: str = "ippo", seeds: Sequence[int] = (0,),
                total_steps: int | None = None, eval_every: int | None = None, eval_episodes: int = 100,
                devices: int | None = None, split: str = "envs",
                out: str | os.PathLike | None = None) -> tuple[Path, dict[str, Any], Any, Setup]:
    """A new run as ``swarm-bench train TASK`` makes it: ``(run_dir, run_cfg, env, setup)``; trains nothing.

    ``overrides`` mixes task and algorithm parameters (:func:`split_overrides`);
    ``total_steps`` is env steps per seed (default :func:`default_total_steps`);
    ``devices``/``split`` spread the run (:func:`.parallel.make_placement`); ``out``
    defaults to ``runs/<task>-<algo>-<timestamp>``. Hand the result to
    :func:`.driver.start_run` to train. ``ValueError`` naming the bad key or setting.
    """
    import time

    from swarm_bench.baselines.config import algo_config
    from swarm_bench.baselines.parallel import make_placement
    from swarm_bench.baselines.run_dir import check_new_run_dir

    if out is not None:
        check_new_run_dir(out)  # first: a refused --out costs nothing and prints no start banner
    total_steps = default_total_steps() if total_steps is None else int(total_steps)
    spec = resolve(task)
    task_ov, algo_ov = split_overrides(spec, overrides, algo)
    resolved = resolve_task(spec, task_ov)
    seeds = [int(s) for s in seeds]
    placement = make_placement(devices, split, num_envs=algo_config(algo, algo_ov).num_envs,
                               num_seeds=len(seeds))
    run_cfg, env, setup = new_run(resolved, None, algo, algo_ov, seeds, total_steps, eval_every,
                                  eval_episodes, placement)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = Path(out) if out else Path("runs") / f"{spec.task_id}-{algo}-{stamp}"
    # Where it ran, for the record (not part of the config hash: placement never changes
    # the arithmetic beyond floating-point reassociation).
    run_cfg["placement"] = {"devices": setup.placement.num_devices, "split": setup.placement.split,
                            "processes": jax.process_count()}
    return run_dir, run_cfg, env, setup
