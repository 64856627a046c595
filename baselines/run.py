"""Run directories: what ``swarm-bench train`` writes, and how to load a trained policy.

A run directory holds::

    config.json          task id, config hash, task overrides + resolved params, belief flag,
                         algorithm name + full config, seeds, budget, versions, device
    metrics.jsonl        one JSON line per train chunk (per-seed training metrics)
    train_episodes.jsonl one JSON line per train chunk: every training episode's team return
    eval_history.jsonl   one line per (evaluation step, seed): the raw episode metrics
    eval.json            marl-eval layout (swarm_bench.evaluation.write_eval_json)
    checkpoints/         ckpt_<update>.msgpack: the seed-vmapped TrainState as data
    learning_curve.png   evaluation curve (95% interval over seeds, random/greedy lines) beside
                         the training curve (baselines/curves.py)
    reference_returns.json  random and greedy team returns on the evaluation keys (cached)
    rollout.mp4          one episode of the final policy (train --video)

    .lock                held (``flock``) by the one process writing the directory

Everything a later process needs (``--resume``, ``swarm-bench eval``) is rebuilt from
``config.json`` by :func:`build_from_config`. A run directory belongs to one run: every
checkpoint records the run's seeds, algorithm, algorithm-config digest and task config
hash, and :func:`check_checkpoint` refuses one that does not match ``config.json``.

This module is the one place that knows a run directory: creating it (:func:`prepare_run`,
:func:`new_run`, :func:`check_new_run_dir`), locking it (:func:`run_lock`), loading it
(:func:`read_run_config`, :func:`load_run`, :func:`load_policy`, :func:`load_policy_at` at other task
settings) and evaluating it
(:func:`run_evaluator`, :func:`evaluate_run_dir`, :func:`write_run_eval`, :func:`write_run_video`).
``swarm-bench train``, ``eval``, ``render``, ``experiment`` and the leaderboard all go through it.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np

import swarm_bench
from swarm_bench.baselines.checkpoint import load_latest
from swarm_bench.baselines.config import AlgoConfig, check_algo
from swarm_bench.baselines.train import Setup, make_setup, seed_keys, vmapped_init
from swarm_bench.core.config import apply_overrides, to_dict
from swarm_bench.core.io import try_lock, unlock
from swarm_bench.registry import resolve, resolved_config

RUN_FORMAT = "swarm-bench-run-v1"
#: Keys of config.json every reader relies on, with their JSON types.
_REQUIRED = {"task_id": str, "task_config_hash": str, "task_overrides": dict, "belief": bool, "algo": str,
             "algo_config": dict, "seeds": list, "total_steps": int, "num_updates": int,
             "steps_per_update": int, "eval_every": int, "eval_episodes": int, "eval_seed": int}
#: The lock file of a run directory.
LOCK_NAME = ".lock"


def versions() -> dict[str, str]:
    """Versions of the packages that determine a run's numbers."""
    import flax
    import optax

    out = {"swarm_bench": swarm_bench.__version__, "jax": jax.__version__, "flax": flax.__version__,
           "optax": optax.__version__, "numpy": np.__version__, "python": platform.python_version()}
    try:
        import mujoco

        out["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return out


def device_description() -> str:
    """E.g. ``"cpu: cpu (2 devices)"`` or ``"gpu: NVIDIA H100 80GB HBM3"``."""
    devs = jax.devices()
    return f"{jax.default_backend()}: {devs[0].device_kind} ({len(devs)} device(s))"


def make_run_config(task: str, task_overrides: dict[str, Any], algo: str, cfg: AlgoConfig,
                    seeds: list[int], total_steps: int, eval_every: int, eval_episodes: int,
                    belief: bool, setup: Setup) -> dict[str, Any]:
    """The ``config.json`` object of a new run (``task_overrides`` already validated)."""
    spec = resolve(task)
    task_cfg = resolved_config(spec, task_overrides)
    return {
        "format": RUN_FORMAT,
        "task_id": spec.task_id,
        "task_config_hash": setup.env.config_hash,
        "task_overrides": {k: getattr(task_cfg, k) for k in task_overrides},
        "task_params": to_dict(task_cfg),
        "belief": bool(belief),
        "algo": algo,
        "algo_config": to_dict(cfg),
        "seeds": [int(s) for s in seeds],
        "total_steps": int(total_steps),
        "num_updates": setup.num_updates,
        "steps_per_update": setup.steps_per_update,
        "eval_every": int(eval_every),
        "eval_episodes": int(eval_episodes),
        "eval_seed": 0,
        "versions": versions(),
        "device": device_description(),
    }


def new_run(task: str, task_overrides: dict[str, Any], algo: str, algo_overrides: dict[str, Any],
            seeds: list[int], total_steps: int, eval_every: int | None = None, eval_episodes: int = 100,
            placement: Any = None) -> tuple[dict[str, Any], Any, Setup]:
    """``(run_cfg, env, setup)`` of a new run, shared by ``swarm-bench train`` and experiments.

    Validates the overrides (``ValueError`` naming the key), builds the (belief-wrapped
    where the algorithm needs it) task and the training :class:`Setup` for
    ``total_steps`` env steps per seed, optionally spread over ``placement``
    (:func:`.train.with_placement`); ``eval_every`` defaults to about 10 evaluations.
    """
    from swarm_bench.baselines.config import ALGORITHMS, algo_config
    from swarm_bench.baselines.driver import default_eval_every
    from swarm_bench.baselines.train import with_placement

    check_algo(algo)
    spec = resolve(task)
    cfg = algo_config(algo, algo_overrides)
    belief = ALGORITHMS[algo][2]
    env = swarm_bench.make(spec.task_id, belief=belief, **task_overrides)
    setup = make_setup(env, algo, cfg, total_steps)
    if placement is not None:
        setup = with_placement(setup, placement)
    eval_every = eval_every or default_eval_every(total_steps)
    run_cfg = make_run_config(spec.task_id, task_overrides, algo, cfg, seeds, total_steps, eval_every,
                              eval_episodes, belief, setup)
    return run_cfg, env, setup


def read_run_config(run_dir: str | os.PathLike) -> dict[str, Any]:
    """Parse ``run_dir/config.json``; ``ValueError`` when missing or malformed."""
    path = Path(run_dir) / "config.json"
    if not path.is_file():
        raise ValueError(f"{run_dir} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    try:
        cfg = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(cfg, dict) or cfg.get("format") != RUN_FORMAT:
        raise ValueError(f"{path} is not a {RUN_FORMAT} config")
    for key, kind in _REQUIRED.items():
        v = cfg.get(key)
        if key not in cfg or not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            what = "lacks" if key not in cfg else f"has a {type(v).__name__} for"
            raise ValueError(f"{path} {what} '{key}' (a JSON {kind.__name__} written by 'swarm-bench "
                             "train'); the file was edited or truncated: restore it from the run's original "
                             "config.json")
    if not all(isinstance(s, int) and not isinstance(s, bool) for s in cfg["seeds"]) or not cfg["seeds"]:
        raise ValueError(f"{path}: 'seeds' must be a non-empty list of integers; restore the original file")
    return cfg


def config_digest(obj: Any) -> str:
    """SHA-256 hex of a JSON object in canonical form (sorted keys): e.g. a run's ``algo_config``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, allow_nan=False).encode()).hexdigest()


def checkpoint_meta(run_cfg: dict[str, Any], update: int) -> dict[str, Any]:
    """Metadata stored in every checkpoint of a run: the update and the run's identity."""
    return {"update": int(update), "task_config_hash": run_cfg["task_config_hash"], "algo": run_cfg["algo"],
            "seeds": [int(s) for s in run_cfg["seeds"]],
            "algo_config_sha256": config_digest(run_cfg["algo_config"])}


def check_checkpoint(meta: dict[str, Any], run_cfg: dict[str, Any], path: os.PathLike | str) -> None:
    """``ValueError`` naming ``path`` when a checkpoint belongs to another run than ``run_cfg``.

    Compares seeds, algorithm, algorithm config (digest) and task config hash, so weights
    of another run that ended up in this directory are never resumed or evaluated.
    """
    want = checkpoint_meta(run_cfg, 0)
    for key in ("task_config_hash", "algo", "seeds", "algo_config_sha256"):
        if meta.get(key) != want[key]:
            raise ValueError(f"checkpoint {path} belongs to another run ({key} {meta.get(key)!r}, "
                             f"config.json says {want[key]!r}); delete it, or evaluate the run it came from")


def check_new_run_dir(run_dir: str | os.PathLike) -> None:
    """``ValueError`` unless ``run_dir`` can hold a new run: absent, or an empty directory.

    A non-empty directory could hold another run's files (its ``checkpoints/``), which
    would then be pruned, resumed or evaluated as this run's; a file is not a directory.
    """
    d = Path(run_dir)
    if d.exists() and not d.is_dir():
        raise ValueError(f"--out {d} is a file, not a directory; give the path of a new directory")
    if (d / "config.json").exists():
        raise ValueError(f"{d} already holds a run; use --resume {d} or another --out")
    other = sorted(p.name for p in d.iterdir() if p.name != LOCK_NAME) if d.is_dir() else []
    if other:
        raise ValueError(f"--out {d} is not empty ({len(other)} entries, e.g. {other[0]!r}) and holds no "
                         "run; give a new or empty directory so no other files mix with this run's")


@contextlib.contextmanager
def run_lock(run_dir: str | os.PathLike) -> Iterator[None]:
    """Hold ``run_dir/.lock`` exclusively while writing the run directory.

    ``flock`` locks die with their process, so a killed run never leaves a stale lock.
    A second writer fails at once with a ``ValueError`` (no waiting, no interleaved files).
    """
    path = Path(run_dir) / LOCK_NAME
    fd = try_lock(path)
    if fd is None:
        raise ValueError(f"{run_dir} is being written by another swarm-bench process (it holds {path}); "
                         "wait for it to finish, or use another directory")
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        unlock(fd)


def build_from_config(run_cfg: dict[str, Any]) -> tuple[Any, Setup]:
    """Rebuild the task env and the training :class:`Setup` from a ``config.json`` object.

    Checks that the rebuilt task has the recorded config hash (``ValueError`` if the
    task definition changed since the run was made).
    """
    algo = run_cfg["algo"]
    check_algo(algo)
    env = swarm_bench.make(run_cfg["task_id"], belief=bool(run_cfg["belief"]), **run_cfg["task_overrides"])
    if env.config_hash != run_cfg["task_config_hash"]:
        raise ValueError(
            f"task {run_cfg['task_id']} now has config hash {env.config_hash}, but the run was made with "
            f"{run_cfg['task_config_hash']}; the task definition changed, so this run cannot be loaded"
        )
    cfg = apply_overrides(AlgoConfig(), run_cfg["algo_config"], owner=f"{algo} (config.json)")
    return env, make_setup(env, algo, cfg, int(run_cfg["total_steps"]))


def state_template(setup: Setup, seeds: list[int]) -> Any:
    """Shapes/dtypes of the seed-vmapped TrainState (no computation: ``jax.eval_shape``)."""
    return jax.eval_shape(lambda k: vmapped_init(setup, k), seed_keys(seeds))


def seed_slice(tree: Any, i: int) -> Any:
    """The ``i``-th seed of a seed-vmapped pytree."""
    return jax.tree.map(lambda x: x[i], tree)


def load_run(run_dir: str | os.PathLike) -> tuple[Any, Setup, dict[int, Any], int]:
    """``(env, setup, params_by_seed, step)`` of a run's latest checkpoint.

    ``env`` is the task env (belief-wrapped when the run used ``ippo-belief``, not
    auto-reset), ``setup`` the training :class:`Setup` (its ``policy`` is the
    actor-critic), ``{seed: params}`` and the env steps per seed the checkpoint was
    trained for. Raises ``ValueError`` for a missing/corrupt checkpoint, one of another
    run (:func:`check_checkpoint`) or a changed task config.
    """
    run_cfg = read_run_config(run_dir)
    env, setup = build_from_config(run_cfg)
    params, step = _latest_params(run_dir, run_cfg, setup)
    return env, setup, params, step


def _latest_params(run_dir: str | os.PathLike, run_cfg: dict[str, Any],
                   setup: Setup) -> tuple[dict[int, Any], int]:
    """``({seed: params}, step)`` of the latest checkpoint of the run built as ``setup``
    (:func:`load_run`'s checks)."""
    seeds = [int(s) for s in run_cfg["seeds"]]
    state, meta, path = load_latest(Path(run_dir) / "checkpoints", state_template(setup, seeds))
    check_checkpoint(meta, run_cfg, path)
    params = {s: seed_slice(state.params, i) for i, s in enumerate(seeds)}
    return params, int(meta["update"]) * setup.steps_per_update


def load_policy(run_dir: str | os.PathLike):
    """Load the latest checkpoint of a run for evaluation.

    Returns ``(env, act_fn, params_by_seed, step)``: as :func:`load_run`, with the
    deterministic policy ``act_fn(params, obs [n_agents, obs_dim], global_state, key) ->
    actions`` in place of the setup. The public form is
    :func:`swarm_bench.baselines.load_policy` (a callable :class:`~.inference.Policy`).
    """
    env, setup, params, step = load_run(run_dir)
    return env, make_act_fn(setup), params, step


def load_policy_at(run_dir: str | os.PathLike, overrides: dict[str, Any]):
    """A run's trained policy, unchanged, on its task with other settings (e.g. another swarm size).

    ``overrides`` (task parameters, e.g. ``{"n_cats": 256, "n_mice": 128}``) are applied over
    the run's own task overrides; unknown keys and bad values get ``swarm_bench.make``'s
    error. Returns ``(env, act_fn, params_by_seed, step)`` like :func:`load_policy`, with
    ``env`` the task at the new settings and ``act_fn`` the run's actor built for it, the
    parameters untouched. ``ValueError`` (one line, naming the fix) when the policy cannot
    run there: a change of agent or target counts with an observation that depends on them
    (``obs_size_invariant`` false, e.g. the dense observation), a one-hot agent id or one
    network per agent, or a changed observation, global-state (centralised actors) or
    action shape.
    """
    from swarm_bench.baselines.policy import make_actor_critic

    if not overrides:
        raise ValueError("--override needs at least one task setting, e.g. --override n_cats=256 n_mice=128")
    run_cfg = read_run_config(run_dir)
    task_id = run_cfg["task_id"]
    # Built first: an unknown key or a bad value fails before any checkpoint is read.
    target = swarm_bench.make(task_id, belief=bool(run_cfg["belief"]), **{**run_cfg["task_overrides"],
                                                                           **overrides})
    env, setup = build_from_config(run_cfg)
    _check_transfer(run_dir, task_id, env, target, setup)  # before reading any weights
    params, step = _latest_params(run_dir, run_cfg, setup)
    policy = make_actor_critic(target, run_cfg["algo"], setup.cfg)
    want = jax.eval_shape(policy.init, jax.random.key(0))["actor"]
    have = jax.tree.map(lambda x: jax.ShapeDtypeStruct(np.shape(x), x.dtype), params[min(params)]["actor"])
    if jax.tree.structure(want) != jax.tree.structure(have) or jax.tree.leaves(want) != jax.tree.leaves(have):
        raise ValueError(f"{run_dir}: the override changes the shapes of the run's actor network "
                         f"(algo {run_cfg['algo']}); only settings that keep the policy's inputs and "
                         "outputs can be evaluated")
    return target, policy.act, params, step


def _check_transfer(run_dir, task_id: str, env, target, setup: Setup) -> None:
    """``ValueError`` naming the problem and the fix when ``setup``'s policy, trained on
    ``env``, cannot act unchanged on ``target`` (see :func:`load_policy_at`)."""
    import dataclasses

    pol = setup.policy
    inner = getattr(env, "unwrapped", env)
    cfg, new_cfg = inner.cfg, getattr(target, "unwrapped", target).cfg
    # Counts of agents and targets are the config's n_* fields (n_cats, n_mice, n_trees, ...).
    resized = [f"{f.name} {getattr(cfg, f.name)} -> {getattr(new_cfg, f.name)}"
               for f in dataclasses.fields(cfg)
               if f.name.startswith("n_") and getattr(cfg, f.name) != getattr(new_cfg, f.name)]
    if target.num_agents != env.num_agents and not resized:
        resized = [f"agents {env.num_agents} -> {target.num_agents}"]
    if resized and not getattr(inner, "obs_size_invariant", False):
        obs = getattr(cfg, "obs", None)
        what = f"obs={obs}" if obs else "its observation"
        ident = " agent_id=false" if pol.use_id else ""
        raise ValueError(f"{run_dir}: {task_id}'s observation ({what}, {pol.obs_dim} floats) depends on the "
                         f"number of agents and targets, so the policy cannot run at {', '.join(resized)}; "
                         f"train with a size-invariant observation (obs=local{ident}: catmouse-continuous "
                         "v0/v1, catmouse-swarm) to evaluate at other sizes")
    if resized and pol.use_id and target.num_agents != env.num_agents:
        raise ValueError(f"{run_dir}: the policy reads a one-hot agent id of {env.num_agents} entries "
                         f"(agent_id=true), so it cannot run at {', '.join(resized)}; train with "
                         "agent_id=false to evaluate at other sizes")
    if pol.independent and target.num_agents != env.num_agents:
        raise ValueError(f"{run_dir}: every agent has its own network (shared_params=false), so the policy "
                         f"cannot run at {', '.join(resized)}; train with shared_params=true agent_id=false")
    if pol.actor_scope == "global" and target.global_state_size != env.global_state_size:
        raise ValueError(f"{run_dir}: the {pol.algo} actor reads the global state ({env.global_state_size} "
                         f"floats here, {target.global_state_size} with the override); use a decentralised "
                         "actor (--algo ippo or mappo) with obs=local to evaluate at other sizes")
    if tuple(target.observation_space.shape) != tuple(env.observation_space.shape):
        raise ValueError(f"{run_dir}: the override changes the observation from {pol.obs_dim} to "
                         f"{int(np.prod(target.observation_space.shape))} floats per agent; the policy's "
                         "input is fixed: keep k_neighbours (and what else sets obs_dim) as trained")
    if target.action_space != env.action_space:
        raise ValueError(f"{run_dir}: the override changes the action space from {env.action_space} to "
                         f"{target.action_space}; keep action_mode as trained")


def typed_overrides(run_dir: str | os.PathLike, overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` of the task of ``run_dir`` as the typed values they resolve to
    (``{"n_cats": "256"}`` -> ``{"n_cats": 256}``); the task's ``ValueError`` for an unknown
    key or a bad value (nothing is built or loaded)."""
    run_cfg = read_run_config(run_dir)
    spec = resolve(run_cfg["task_id"])
    cfg = resolved_config(spec, {**run_cfg["task_overrides"], **overrides})
    return {k: getattr(cfg, k) for k in overrides}


def transfer_dir_name(overrides: dict[str, Any], episodes: int, eval_seed: int, gamma: float) -> str:
    """Folder name (inside the run) of an evaluation at other task settings, e.g.
    ``transfer_n_cats256_n_mice128_100ep_key0`` (keys sorted; ``_gamma0.9`` for gamma != 0.99)."""
    import re

    parts = "_".join(f"{k}{v}" for k, v in sorted(overrides.items()))
    parts = re.sub(r"[^A-Za-z0-9_.+-]", "-", parts)[:120]  # a safe, bounded file name
    return f"transfer_{parts}_{other_eval_dir(episodes, eval_seed, gamma)[5:]}"


def make_act_fn(setup: Setup):
    """The deterministic evaluation policy of a run (shared by train-time and ``swarm-bench eval``)."""
    return setup.policy.act


# --- Creating a run (what ``swarm-bench train TASK`` does before training) -----------------

def default_total_steps() -> int:
    """Env steps per seed of a run that names none (``config.DEFAULT_STEPS_CPU`` on CPU, else
    ``config.DEFAULT_STEPS_ACCEL``)."""
    from swarm_bench.baselines.config import DEFAULT_STEPS_ACCEL, DEFAULT_STEPS_CPU

    return DEFAULT_STEPS_CPU if jax.default_backend() == "cpu" else DEFAULT_STEPS_ACCEL


def split_overrides(task: str, items: dict[str, Any], algo: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """Route ``key=value`` overrides to the task or the algorithm config: ``(task_ov, algo_ov)``.

    A ``task.`` or ``algo.`` prefix says which; otherwise the key's owner decides. Raises
    ``ValueError`` listing both sets of valid keys when a key belongs to neither, or asking
    for a prefix when it belongs to both.
    """
    import dataclasses

    from swarm_bench.core.config import valid_keys_message

    spec = resolve(task)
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
                f"{algo}.\nTask keys:\n{valid_keys_message(resolved_config(spec, {}))}\n"
                f"Algorithm keys:\n{valid_keys_message(algo_config(algo))}"
            )
    return task_ov, algo_ov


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

    total_steps = default_total_steps() if total_steps is None else int(total_steps)
    spec = resolve(task)
    task_ov, algo_ov = split_overrides(spec.task_id, overrides, algo)
    seeds = [int(s) for s in seeds]
    placement = make_placement(devices, split, num_envs=algo_config(algo, algo_ov).num_envs,
                               num_seeds=len(seeds))
    run_cfg, env, setup = new_run(spec.task_id, task_ov, algo, algo_ov, seeds, total_steps, eval_every,
                                  eval_episodes, placement)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = Path(out) if out else Path("runs") / f"{spec.task_id}-{algo}-{stamp}"
    # Where it ran, for the record (not part of the config hash: placement never changes
    # the arithmetic beyond floating-point reassociation).
    run_cfg["placement"] = {"devices": setup.placement.num_devices, "split": setup.placement.split,
                            "processes": jax.process_count()}
    return run_dir, run_cfg, env, setup


# --- Evaluating a run ----------------------------------------------------------------------

_EVALUATORS: dict[tuple, Any] = {}


def run_evaluator(env, setup: Setup, batch_size: int | None = None):
    """The compiled deterministic evaluator ``runner(params, keys) -> metrics`` of a run's policy.

    Without ``batch_size`` one evaluator is kept per distinct run configuration
    (``train.fingerprint``), so training's periodic evaluations and the leaderboard's
    re-evaluations compile once; ``batch_size`` (episodes at once) builds a fresh one.
    """
    from swarm_bench import evaluation
    from swarm_bench.baselines.train import fingerprint

    if batch_size is not None:
        return evaluation.make_evaluator(env, make_act_fn(setup), batch_size=batch_size)
    key = fingerprint(setup)
    if key not in _EVALUATORS:
        _EVALUATORS.clear()
        _EVALUATORS[key] = evaluation.make_evaluator(env, make_act_fn(setup))
    return _EVALUATORS[key]


def evaluate_run_dir(run_dir: str | os.PathLike, episodes: int = 1000, eval_seed: int = 0,
                     gamma: float = 0.99, batch_size: int | None = None,
                     overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Evaluate the latest checkpoint of every seed of a run directory (what ``eval RUN_DIR`` does).

    Every seed runs the same ``episodes`` episodes of evaluation key set ``eval_seed``.
    With ``overrides`` (task parameters) the unchanged policy runs on the task at those
    settings instead (:func:`load_policy_at`; ``env`` is then that task).
    Returns a dict with ``run_cfg`` (config.json), ``env``, ``params_by_seed``,
    ``step`` (env steps per seed the checkpoint was trained for), ``algo``,
    ``task_id``, ``config_hash`` and ``results`` (``{seed: evaluate() result}``, NumPy
    arrays over episodes). Writes nothing. ``ValueError`` for a missing or broken run.
    """
    from swarm_bench import baselines, evaluation

    run_dir = os.fspath(run_dir)
    if not os.path.isdir(run_dir):
        raise ValueError(
            f"{run_dir!r} is not a directory. Give a run directory written by 'swarm-bench train', "
            "or a task id with --policy {random,greedy}"
        )
    cfg_path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(cfg_path):
        raise ValueError(f"{run_dir!r} has no config.json; is it a run directory written by "
                         "'swarm-bench train'?")
    # Read as plain JSON here: load_policy checks the file against the run format.
    try:
        with open(cfg_path) as fh:
            run_cfg = json.load(fh)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{cfg_path} is not valid JSON ({exc})") from None
    if overrides:
        env, act_fn, params_by_seed, step = load_policy_at(run_dir, overrides)
    else:
        env, act_fn, params_by_seed, step = baselines.load_policy(run_dir)
    if not params_by_seed:
        raise ValueError(f"{run_dir!r} holds no trained parameters (no seeds)")
    runner = evaluation.make_evaluator(env, act_fn, gamma=gamma, batch_size=batch_size)
    keys = evaluation.eval_keys(eval_seed, episodes)
    results = {int(seed): runner(params, keys) for seed, params in sorted(params_by_seed.items())}
    return {
        "run_cfg": run_cfg,
        "env": env,
        "params_by_seed": params_by_seed,
        "step": int(step),
        "algo": _algo_name(run_cfg, run_dir),
        "task_id": str(run_cfg.get("task_id") or run_cfg.get("task") or env.task_id),
        "config_hash": getattr(env, "config_hash", ""),
        "results": results,
    }


def write_run_eval(run_dir: str | os.PathLike, out: str | os.PathLike | None = None, episodes: int = 1000,
                   eval_seed: int = 0, gamma: float = 0.99, batch_size: int | None = None,
                   n_boot: int = 2000, overrides: dict[str, Any] | None = None) -> tuple[dict[str, Any], str]:
    """Evaluate a run directory (:func:`evaluate_run_dir`) and (re)write ``eval.json``.

    With ``overrides`` (task parameters, e.g. another swarm size: :func:`load_policy_at`)
    the file goes into ``out`` or by default ``RUN_DIR/<transfer_dir_name(...)>/``, never
    into the run's own ``eval.json``, and its metadata records the overrides.

    The file goes into ``out``; by default into the run directory itself (under its
    lock), or, when the run's ``eval.json`` holds evaluations made with other settings
    (training evaluates 100 episodes), into ``RUN_DIR/<other_eval_dir(...)>/``, so
    ``swarm-bench eval RUN_DIR`` always evaluates and never drops the training's record.
    Evaluation steps already in that file made the same way (task config hash,
    episodes, key set, gamma) are kept; the re-evaluated step is replaced. Returns
    ``(eval.json object, its path)``. ``ValueError`` for a bad setting, another run's
    directory as ``out``, or a run's own ``eval.json`` made another way (its
    evaluations would be dropped).
    """
    from swarm_bench import evaluation

    evaluation.check_eval_settings(episodes, eval_seed, gamma, batch_size, n_boot)
    run_dir = os.fspath(run_dir)
    made = _eval_settings(os.path.join(run_dir, "eval.json"))
    overrides = typed_overrides(run_dir, overrides) if overrides else {}
    if overrides:
        if out is None:
            out = os.path.join(run_dir, transfer_dir_name(overrides, episodes, eval_seed, gamma))
        elif os.path.realpath(out) == os.path.realpath(run_dir):
            default = os.path.join(run_dir, transfer_dir_name(overrides, episodes, eval_seed, gamma))
            raise ValueError(f"--out {out} is the run itself: an evaluation with --override goes elsewhere "
                             f"(the run's eval.json holds its own task's results); drop --out for {default} "
                             "or give another directory")
    if out is None and made not in (None, (episodes, eval_seed, gamma)):
        # The run's eval.json holds evaluations made another way (training's 100 episodes):
        # rather than refuse (or drop them), this one gets a folder of its own in the run.
        out = os.path.join(run_dir, other_eval_dir(episodes, eval_seed, gamma))
    target = os.fspath(out) if out is not None else run_dir
    _check_eval_target(run_dir, target, episodes, eval_seed, gamma)  # refuse early, not after minutes
    ev = evaluate_run_dir(run_dir, episodes=episodes, eval_seed=eval_seed, gamma=gamma, batch_size=batch_size,
                          overrides=overrides)
    env, run_cfg, step, params_by_seed = ev["env"], ev["run_cfg"], ev["step"], ev["params_by_seed"]
    algo, task_id, config_hash = ev["algo"], ev["task_id"], ev["config_hash"]
    path = os.path.join(target, "eval.json")
    earlier = _earlier_steps(path, task_id, algo, config_hash, episodes, eval_seed, gamma)
    results = {}
    for seed, res in ev["results"].items():
        results[seed] = dict(earlier.get(seed, {}))
        results[seed][step] = res
    meta = {
        "source": "run_dir",
        "run_dir": os.path.abspath(run_dir),
        "config_hash": config_hash,
        "task_config": evaluation.task_config(env),
        "belief": bool(run_cfg.get("belief", False)),
        "episodes": episodes,
        "eval_seed": eval_seed,
        "eval_key_sets": {f"run_{int(s)}": eval_seed for s in params_by_seed},
        "gamma": gamma,
        "n_agents": env.num_agents,
        "max_steps": env.cfg.max_steps,
        "trained_steps": int(step),
    }
    if overrides:
        meta["task_overrides"] = {**run_cfg.get("task_overrides", {}), **overrides}
        meta["transfer"] = {"overrides": overrides, "trained_config_hash": run_cfg.get("task_config_hash"),
                            "trained_task_overrides": run_cfg.get("task_overrides", {})}
    own = os.path.realpath(target) == os.path.realpath(run_dir)
    # A training process writing the run owns its eval.json meanwhile.
    with run_lock(run_dir) if own else contextlib.nullcontext():
        obj = evaluation.write_eval_json(path, evaluation.ENV_NAME, task_id, algo, results, meta,
                                         n_boot=n_boot)
    return obj, path


def other_eval_dir(episodes: int, eval_seed: int, gamma: float) -> str:
    """Folder name (inside the run) of an evaluation made with other settings than the run's
    ``eval.json``: ``eval_1000ep_key0`` (``_gamma0.9`` added for a gamma other than 0.99)."""
    return f"eval_{episodes}ep_key{eval_seed}" + ("" if gamma == 0.99 else f"_gamma{gamma:g}")


def _eval_settings(path: str) -> tuple[int, int, float] | None:
    """``(episodes, eval_seed, gamma)`` an eval.json was made with; None when unreadable or absent."""
    try:
        with open(path) as fh:
            meta = json.load(fh)["metadata"]
        return (meta["episodes"], meta["eval_seed"], meta.get("gamma", 0.99))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _check_eval_target(run_dir: str, out: str, episodes: int, eval_seed: int, gamma: float) -> None:
    """``ValueError`` when evaluating ``run_dir`` into ``out`` would replace a training run's ``eval.json``.

    Another run directory as ``out`` is refused; so is the run's own ``eval.json`` when
    it holds evaluations made another way (episodes, key set, gamma): those would be
    dropped, not merged (:func:`_earlier_steps`).
    """
    is_run = os.path.exists(os.path.join(out, "config.json"))
    if is_run and os.path.realpath(out) != os.path.realpath(run_dir):
        raise ValueError(f"--out {out} is another training run's directory; its eval.json belongs to that "
                         "run: give another --out")
    path = os.path.join(out, "eval.json")
    made = _eval_settings(path)
    if made is None:
        return  # nothing readable to lose
    if is_run and made != (episodes, eval_seed, gamma):
        raise ValueError(f"{path} holds the run's evaluations made with {made[0]} episodes, eval seed "
                         f"{made[1]}, gamma {made[2]}; this evaluation differs and would replace them: write "
                         "it elsewhere with --out DIR (or evaluate with the same settings to add to them)")


def _earlier_steps(path: str, task_id: str, algo: str, config_hash: str, episodes: int, eval_seed: int,
                   gamma: float) -> dict[int, dict[int, dict[str, list[float]]]]:
    """Evaluation steps already in ``path`` (written during training) to keep.

    Only kept when they were made the same way (same task config hash, episodes,
    evaluation key set and gamma); the step being re-evaluated is replaced. Returns
    ``{seed: {step: metric lists}}``, empty when there is nothing compatible.
    """
    from swarm_bench.evaluation import ENV_NAME

    try:
        with open(path) as fh:
            old = json.load(fh)
        meta = old["metadata"]
        runs = old[ENV_NAME][task_id][algo]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    same = (meta.get("config_hash") == config_hash and meta.get("episodes") == episodes
            and meta.get("eval_seed") == eval_seed and meta.get("gamma", 0.99) == gamma)
    if not same or not isinstance(runs, dict):
        return {}
    out: dict[int, dict[int, dict[str, list[float]]]] = {}
    for run_name, run in runs.items():
        if not (run_name.startswith("run_") and run_name[4:].isdigit()):
            continue
        for step_name, metrics in run.items():
            if step_name.startswith("step_") and step_name[5:].isdigit() and isinstance(metrics, dict):
                lists = {k: v for k, v in metrics.items() if k != "step_count"}
                out.setdefault(int(run_name[4:]), {})[int(step_name[5:])] = lists
    return out


def _algo_name(run_cfg: dict[str, Any], run_dir: str) -> str:
    """Algorithm name from the run's config.json (``algo`` or ``algorithm``)."""
    for key in ("algo", "algorithm"):
        if isinstance(run_cfg.get(key), str) and run_cfg[key]:
            return run_cfg[key]
    return os.path.basename(os.path.normpath(run_dir))


#: File :func:`write_run_video` writes into the run directory (``train --video``).
VIDEO_NAME = "rollout.mp4"


def write_run_video(run_dir: str | os.PathLike, log=print) -> Path:
    """One episode of ``run_dir``'s final policy (first seed) as ``run_dir/rollout.mp4``; returns the path.

    Only the writing process writes (several hosts: process 0). ``ValueError`` with the
    fix when the render extra or an OpenGL backend is missing.
    """
    from swarm_bench.baselines import load_policy
    from swarm_bench.baselines.parallel import is_writer
    from swarm_bench.rendering.deps import MissingRenderDependency
    from swarm_bench.rendering.episodes import render_episodes
    from swarm_bench.rendering.gl import NoGLBackend

    run_dir = Path(run_dir)
    out = run_dir / VIDEO_NAME
    if not is_writer():  # several hosts: process 0 writes run files
        return out
    policy = load_policy(run_dir)
    try:
        info = render_episodes(policy.env, policy.act_fn, policy.params, str(out))
    except (MissingRenderDependency, NoGLBackend) as exc:
        raise ValueError(f"training finished ({run_dir} is complete) but --video failed: {exc}") from None
    log(f"video: {out} ({info['frames']} frames, seed {policy.seed})")
    return out
