"""Deterministic evaluation of a policy on fixed evaluation keys, and ``eval.json``.

One mechanism serves trained baselines and scripted policies alike::

    act_fn(params, obs, global_state, key, state=None) -> actions
        obs:          [n_agents, obs_dim] float32 (one episode, not batched)
        global_state: [global_state_size] float32
        key:          PRNG key for this step's action sampling
        state:        the env state (passed only when ``act_fn`` has a ``state``
                      parameter or ``**kwargs``; scripted policies such as
                      ``env.greedy_actions`` need it, learned policies must not use it)
        actions:      [n_agents, *action_shape] (int32 for discrete tasks)

:func:`evaluate` runs ``episodes`` episodes in parallel (``jax.vmap``) inside one jitted
``lax.scan`` over ``env.cfg.max_steps`` steps. Each episode runs exactly once, without
auto-reset: once it is done its state is frozen and later steps add nothing.

Evaluation keys: :func:`eval_keys` derives episode keys from
``jax.random.fold_in(jax.random.key(EVAL_SEED_BASE), eval_seed)``. Training code seeds
from ``jax.random.key(seed)``; the evaluation root is a different key and ``fold_in``
a different derivation, so evaluation episodes never replay training episodes, and the
same ``(eval_seed, episodes)`` always gives the same initial states (common random
numbers across algorithms and training seeds).

Metrics (one value per episode; "team" always means summed over all agents/cats):

- ``team_return``: undiscounted sum over the episode's steps and over agents of reward;
- ``return_agent_<i>``: undiscounted return of agent ``i`` alone (from
  ``return_per_agent`` ``[episodes, n_agents]``);
- ``discounted_return``: ``sum_t gamma^t * sum_i r_i,t`` (t from 0; the paper's metric),
  team sum, ``gamma`` 0.99 by default;
- ``episode_length``: steps until terminated or truncated;
- ``catch_rate``: fraction of targets (mice caught / trees cut) no longer active at the
  episode's end, from ``env.locality_view(final_state).target_active``;
- ``belief_error``: where the env emits ``info["belief_error"]``, the mean over the
  episode's steps of the mean of ``info["belief_error"]`` (units of that field).
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import platform
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from swarm_bench import stats
from swarm_bench.core import numbers
from swarm_bench.core.io import atomic_write_json

#: Root of all evaluation keys (see the module docstring). Never used by training code.
EVAL_SEED_BASE = 0xE7A1_5EED
#: Environment name used as the top-level key of ``eval.json`` (marl-eval layout).
ENV_NAME = "swarm-bench"
#: Keys of ``eval.json`` that are not part of the marl-eval layout.
EXTRA_KEYS = ("summary", "metadata")
#: Largest evaluation key set index (keys derive from it as 31-bit data).
MAX_EVAL_SEED = 2**31 - 1
#: Upper bounds of the evaluation settings: each sizes an array (``--n-boot`` the bootstrap
#: replicates, ``--episodes`` the vmapped episodes, ``--seeds`` the scripted key sets), so a
#: typo's extra zeros is a one-line refusal, not gigabytes of memory.
MAX_N_BOOT = 100_000
MAX_EPISODES = 1_000_000
MAX_KEY_SETS = 1_000

METRIC_DOCS = {
    "team_return": "undiscounted episode return summed over all agents (cats)",
    "return_agent_<i>": "undiscounted episode return of agent i alone",
    "discounted_return": "sum_t gamma^t * (reward summed over all agents), t from 0",
    "episode_length": "steps until the episode terminated or was truncated",
    "catch_rate": "fraction of targets (mice caught / trees cut) inactive at the episode end",
    "belief_error": "mean over the episode's steps of the mean of info['belief_error']",
}


def eval_keys(eval_seed: int, episodes: int) -> jax.Array:
    """``[episodes]`` PRNG keys of evaluation key set ``eval_seed`` (module docstring)."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    root = jax.random.fold_in(jax.random.key(EVAL_SEED_BASE), int(eval_seed))
    return jax.random.split(root, int(episodes))


def _wants_state(act_fn: Callable[..., Any]) -> bool:
    """True when ``act_fn`` accepts a ``state`` keyword (or ``**kwargs``)."""
    try:
        sig = inspect.signature(act_fn)
    except (TypeError, ValueError):
        return False
    return any(p.name == "state" or p.kind is inspect.Parameter.VAR_KEYWORD
               for p in sig.parameters.values())


def _max_steps(env: Any) -> int:
    cfg = getattr(env, "cfg", None)
    steps = getattr(cfg, "max_steps", None)
    if not isinstance(steps, int) or steps < 1:
        raise ValueError(
            f"{getattr(env, 'task_id', env)}: cannot find the episode limit env.cfg.max_steps; "
            "pass max_steps= to evaluate()"
        )
    return steps


def make_evaluator(env: Any, act_fn: Callable[..., Any], gamma: float = 0.99,
                   max_steps: int | None = None,
                   batch_size: int | None = None) -> Callable[[Any, jax.Array], dict[str, np.ndarray]]:
    """Compile-once form of :func:`evaluate`: returns ``run(params, keys) -> metrics``.

    ``keys`` is a ``[episodes]`` batch of episode keys (:func:`eval_keys`). Calls with
    params of the same structure and the same number of keys reuse one compilation,
    so evaluating many seeds of a run costs one compile. ``batch_size`` bounds how
    many episodes run at once (memory); the last chunk is padded to the same size, so
    chunking changes no result and compiles once.
    """
    if batch_size is not None and batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    from_env = max_steps is None
    horizon = _max_steps(env) if from_env else int(max_steps)
    if horizon < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    pass_state = _wants_state(act_fn)
    n = env.num_agents

    def act(params, state, obs, k):
        kwargs = {"state": state} if pass_state else {}
        return act_fn(params, obs, env.global_state(state), k, **kwargs)

    def one_step(params, k):
        s, ts = env.reset(k)
        return env.step(s, act(params, s, ts.obs, k))[1].info

    def episode(params, ep_key, has_belief):
        reset_key, act_key = jax.random.split(ep_key)
        state, ts = env.reset(reset_key)
        # Only the observation is carried (reset and step infos may hold different keys).
        carry0 = (state, ts.obs, jnp.bool_(False), jnp.zeros((n,), jnp.float32), jnp.float32(0.0),
                  jnp.int32(0), jnp.float32(0.0))

        def body(carry, t):
            state, obs, done, ret, disc, length, berr = carry
            actions = act(params, state, obs, jax.random.fold_in(act_key, t))
            new_state, new_ts = env.step(state, actions)
            alive = ~done
            r = jnp.where(alive, new_ts.reward.astype(jnp.float32), 0.0)
            ret = ret + r
            disc = disc + jnp.float32(gamma) ** t.astype(jnp.float32) * jnp.sum(r)
            length = length + alive.astype(jnp.int32)
            if has_belief:
                berr = berr + jnp.where(alive, jnp.mean(new_ts.info["belief_error"]), 0.0)
            # Freeze finished episodes: keep the terminal state and observation.
            keep = lambda old, new: jax.tree.map(lambda o, x: jnp.where(done, o, x), old, new)
            state = keep(state, new_state)
            obs = keep(obs, new_ts.obs)
            return (state, obs, done | new_ts.done, ret, disc, length, berr), None

        (state, _, done, ret, disc, length, berr), _ = jax.lax.scan(
            body, carry0, jnp.arange(horizon, dtype=jnp.int32))
        active = env.locality_view(state).target_active
        out = {
            "team_return": jnp.sum(ret),
            "return_per_agent": ret,
            "discounted_return": disc,
            "episode_length": length,
            # Count / total (not 1 - mean) so a full catch is exactly 1 and none exactly 0.
            "catch_rate": jnp.sum(~active).astype(jnp.float32) / active.shape[0],
            "done": done,
        }
        if has_belief:
            out["belief_error"] = berr / jnp.maximum(length, 1).astype(jnp.float32)
        return out

    compiled: dict[bool, Callable[..., Any]] = {}

    def run(params: Any, keys: jax.Array) -> dict[str, np.ndarray]:
        keys = _episode_keys(keys, None)
        # Abstract trace (no compute) to learn whether the env reports a belief error.
        has_belief = "belief_error" in jax.eval_shape(one_step, params, keys[0])
        if has_belief not in compiled:
            compiled[has_belief] = jax.jit(jax.vmap(lambda p, k: episode(p, k, has_belief),
                                                    in_axes=(None, 0)))
        fn = compiled[has_belief]
        total = keys.shape[0]
        if batch_size is None or total <= batch_size:
            res = jax.device_get(fn(params, keys))
        else:
            chunks = []
            for start in range(0, total, batch_size):
                part = keys[start:start + batch_size]
                pad = batch_size - part.shape[0]
                if pad:  # repeat keys to keep one shape; the padded results are dropped
                    part = jnp.concatenate([part, keys[:pad]])
                out = jax.device_get(fn(params, part))
                chunks.append({k: np.asarray(v)[: batch_size - pad] for k, v in out.items()})
            res = {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
        done = np.asarray(res.pop("done"))
        if from_env and not done.all():
            raise RuntimeError(
                f"{getattr(env, 'task_id', env)}: {int((~done).sum())} of {done.size} episodes did "
                f"not end within env.cfg.max_steps={horizon}; the env's time limit is broken"
            )
        return {k: np.asarray(v) for k, v in res.items()}

    return run


def evaluate(env: Any, act_fn: Callable[..., Any], params: Any, key: jax.Array, episodes: int | None = None,
             gamma: float = 0.99, max_steps: int | None = None,
             batch_size: int | None = None) -> dict[str, np.ndarray]:
    """Run full episodes of ``act_fn`` on ``env`` and return per-episode metrics.

    Args:
        env: a task env (or wrapper) with ``reset``, ``step``, ``global_state``,
            ``locality_view`` and ``cfg.max_steps``; not auto-resetting.
        act_fn: policy, see the module docstring.
        params: passed through to ``act_fn`` unchanged (a pytree, or None).
        key: either one PRNG key, split into ``episodes`` episode keys, or a batch of
            ``[episodes]`` keys such as :func:`eval_keys` returns (then ``episodes``
            may be omitted). Each episode key is split into a reset key and an action
            key; step ``t`` acts with ``fold_in(action_key, t)``.
        episodes: number of episodes run in parallel.
        gamma: discount of ``discounted_return``.
        max_steps: scan length; defaults to ``env.cfg.max_steps`` (then every episode
            must have ended, else ``RuntimeError``). A shorter value cuts episodes off.
        batch_size: at most this many episodes at once (None: all; see
            :func:`make_evaluator`).

    Returns:
        dict of NumPy arrays over episodes (see the module docstring for units):
        ``team_return`` [E] f32, ``return_per_agent`` [E, n_agents] f32,
        ``discounted_return`` [E] f32, ``episode_length`` [E] int32, ``catch_rate``
        [E] f32 and, where the env emits it, ``belief_error`` [E] f32.
    """
    keys = _episode_keys(key, episodes)
    return make_evaluator(env, act_fn, gamma=gamma, max_steps=max_steps,
                          batch_size=batch_size)(params, keys)


def _episode_keys(key: Any, episodes: int | None) -> jax.Array:
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    batched = key.ndim == (1 if typed else 2)
    if batched:
        if episodes is not None and episodes != key.shape[0]:
            raise ValueError(f"got {key.shape[0]} episode keys but episodes={episodes}")
        return key
    if episodes is None or episodes < 1:
        raise ValueError(f"episodes must be >= 1 when one key is given, got {episodes}")
    return jax.random.split(key, int(episodes))


def metric_lists(result: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Flatten an :func:`evaluate` result into marl-eval metrics (one float per episode).

    ``return_per_agent`` becomes ``return_agent_0``, ``return_agent_1``, ...
    """
    out: dict[str, list[float]] = {}
    for name, v in result.items():
        v = np.asarray(v)
        if name == "return_per_agent":
            for i in range(v.shape[1]):
                out[f"return_agent_{i}"] = [float(x) for x in v[:, i]]
        else:
            out[name] = [float(x) for x in v.reshape(-1)]
    return out


def build_eval_json(env_name: str, task_id: str, algo: str,
                    results_by_seed: dict[int, dict[int, dict[str, Any]]],
                    metadata: dict[str, Any], n_boot: int = stats.DEFAULT_N_BOOT) -> dict[str, Any]:
    """The ``eval.json`` object (see :func:`write_eval_json`) without writing it."""
    if not results_by_seed:
        raise ValueError("results_by_seed is empty; evaluate at least one seed")
    runs: dict[str, Any] = {}
    final: dict[int, dict[str, list[float]]] = {}
    for seed in sorted(results_by_seed):
        by_step = results_by_seed[seed]
        if not by_step:
            raise ValueError(f"seed {seed} has no evaluation steps")
        run: dict[str, Any] = {}
        for step in sorted(by_step):
            metrics = by_step[step]
            if "return_per_agent" in metrics or any(isinstance(v, np.ndarray) for v in metrics.values()):
                metrics = metric_lists(metrics)
            run[f"step_{step}"] = {"step_count": int(step), **metrics}
        final[seed] = run[f"step_{max(by_step)}"]
        run["absolute_metrics"] = {k: v for k, v in final[seed].items() if k != "step_count"}
        runs[f"run_{seed}"] = run
    names = sorted({k for m in final.values() for k in m if k != "step_count"})
    summary = {}
    for name in names:
        per_seed = [final[s][name] for s in sorted(final) if name in final[s]]
        summary[name] = stats.summarise(per_seed, n_boot=n_boot, seed=0)
    meta = {
        "env_name": env_name,
        "task_id": task_id,
        "algo": algo,
        "seeds": sorted(int(s) for s in results_by_seed),
        "metrics": METRIC_DOCS,
        "summary_of": "absolute_metrics (the last evaluation step of each run)",
        "statistics": {
            "ci95": "95% percentile interval of the mean, two-level bootstrap: resample seeds, "
                    "then episodes within each seed (swarm_bench.stats)",
            "iqm": "interquartile mean of all episodes pooled (scipy.stats.trim_mean(x, 0.25))",
            "n_boot": n_boot,
            "bootstrap_seed": 0,
        },
        "versions": _versions(),
        **metadata,
    }
    return {env_name: {task_id: {algo: runs}}, "summary": summary, "metadata": meta}


def write_eval_json(path: str, env_name: str, task_id: str, algo: str,
                    results_by_seed: dict[int, dict[int, dict[str, Any]]],
                    metadata: dict[str, Any], n_boot: int = stats.DEFAULT_N_BOOT) -> dict[str, Any]:
    """Write ``eval.json`` atomically and return the object written.

    Layout (marl-eval plus two extra top-level keys)::

        {env_name: {task_id: {algo: {"run_<seed>": {
             "step_<k>": {"step_count": k, "<metric>": [one float per episode], ...},
             "absolute_metrics": {"<metric>": [...]}}}}},   # = the last step
         "summary": {"<metric>": {"mean", "iqm", "ci95": [lo, hi], "iqm_ci95", "std",
                                  "seed_std", "n_seeds", "n_episodes"}},
         "metadata": {...}}

    Pass :func:`marl_eval_view` of the object to marl-eval tools. ``results_by_seed``
    maps seed -> evaluation step (env steps trained) -> an :func:`evaluate` result or
    ready metric lists. ``metadata`` entries (task config hash, episodes, eval seed,
    ...) are merged over the defaults (metric definitions, statistics used, versions).
    """
    obj = build_eval_json(env_name, task_id, algo, results_by_seed, metadata, n_boot=n_boot)
    atomic_write_json(path, obj, indent=1)
    return obj


def marl_eval_view(obj: dict[str, Any]) -> dict[str, Any]:
    """The marl-eval part of an ``eval.json`` object (drops ``summary``/``metadata``)."""
    return {k: v for k, v in obj.items() if k not in EXTRA_KEYS}


def check_eval_settings(episodes: int, eval_seed: int = 0, gamma: float = 0.99, batch_size: int | None = None,
                        n_boot: int = stats.DEFAULT_N_BOOT, key_sets: int = 1) -> None:
    """``ValueError`` naming the option (``--episodes``, ...) when an evaluation setting is out of range.

    ``key_sets`` evaluation key sets ``eval_seed .. eval_seed + key_sets - 1`` are used
    (a scripted policy's stand-ins for training seeds; 1 for a run directory).
    """
    for flag, value, hi in (("--episodes", episodes, MAX_EPISODES), ("--n-boot", n_boot, MAX_N_BOOT),
                            ("--seeds", key_sets, MAX_KEY_SETS)):
        if not 1 <= value <= hi:
            raise ValueError(f"{flag} must be in [1, {hi:,}], got {numbers.shown(value)}")
    if batch_size is not None and batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {batch_size}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"--gamma must be in [0, 1], got {gamma}")
    # Evaluation key sets are folded into a PRNG key as unsigned 32-bit data.
    last = eval_seed + max(key_sets, 1) - 1
    if eval_seed < 0 or last > MAX_EVAL_SEED:
        raise ValueError(f"--eval-seed must be an integer in [0, {MAX_EVAL_SEED}] (with --policy, also "
                         f"--eval-seed + --seeds - 1), got {eval_seed}; the boards use --eval-seed 0")


def task_config(env: Any) -> dict[str, Any] | None:
    """The env's resolved task parameters as a plain dict (None if it has no dataclass cfg)."""
    cfg = getattr(env, "cfg", None)
    return dataclasses.asdict(cfg) if dataclasses.is_dataclass(cfg) else None


def evaluate_scripted(task: str, policy: str, out: str | os.PathLike, overrides: dict[str, Any] | None = None,
                      seeds: int = 10, episodes: int = 1000, eval_seed: int = 0, gamma: float = 0.99,
                      batch_size: int | None = None,
                      n_boot: int = stats.DEFAULT_N_BOOT) -> tuple[dict[str, Any], str]:
    """Evaluate a scripted policy on a task and write ``out/eval.json`` (``swarm-bench eval TASK --policy``).

    ``seeds`` independent evaluation key sets ``eval_seed, eval_seed + 1, ...`` stand in
    for training seeds (``run_<i>`` in the file), so the statistics are computed as for a
    trained run; each runs ``episodes`` episodes. ``policy`` is a name of
    :data:`swarm_bench.policies.POLICIES`, ``overrides`` task parameters (validated as
    ``make`` does). Returns ``(eval.json object, its path)``. ``ValueError`` for a bad
    setting, a directory as ``task``, or an ``out`` that is a training run directory
    (its ``eval.json`` is the run's own).
    """
    import swarm_bench
    from swarm_bench.policies import POLICIES, make_policy

    check_eval_settings(episodes, eval_seed, gamma, batch_size, n_boot, key_sets=seeds)
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; choose one of {', '.join(sorted(POLICIES))}")
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {seeds}")
    if os.path.isdir(task):
        raise ValueError(f"{os.fspath(task)!r} is a directory; with --policy give a task id "
                         "(see 'swarm-bench list')")
    out = os.fspath(out)
    if os.path.exists(os.path.join(out, "config.json")):
        # Its eval.json holds the training run's own evaluations (what 'submit' reads).
        raise ValueError(f"--out {out} is a training run directory; a scripted policy's eval.json "
                         "would replace the run's: give another --out")
    overrides = dict(overrides or {})
    env = swarm_bench.make(task, **overrides)
    runner = make_evaluator(env, make_policy(policy, env), gamma=gamma, batch_size=batch_size)
    key_sets = [eval_seed + i for i in range(seeds)]
    results = {i: {0: runner(None, eval_keys(ks, episodes))} for i, ks in enumerate(key_sets)}
    meta = {
        "source": "scripted",
        "policy": policy,
        "config_hash": env.config_hash,
        "task_overrides": overrides,
        "task_config": task_config(env),
        "episodes": episodes,
        "eval_seed": eval_seed,
        "eval_key_sets": {f"run_{i}": ks for i, ks in enumerate(key_sets)},
        "gamma": gamma,
        "n_agents": env.num_agents,
        "max_steps": env.cfg.max_steps,
    }
    path = os.path.join(out, "eval.json")
    return write_eval_json(path, ENV_NAME, env.task_id, policy, results, meta, n_boot=n_boot), path


def _versions() -> dict[str, str]:
    import swarm_bench

    return {"swarm_bench": swarm_bench.__version__, "jax": jax.__version__,
            "python": platform.python_version()}


# --- Where an evaluation of a run directory goes, and what it may replace -------------------

def other_eval_dir(episodes: int, eval_seed: int, gamma: float) -> str:
    """Folder name (inside the run) of an evaluation made with other settings than the run's
    ``eval.json``: ``eval_1000ep_key0`` (``_gamma0.9`` added for a gamma other than 0.99)."""
    return f"eval_{episodes}ep_key{eval_seed}" + ("" if gamma == 0.99 else f"_gamma{gamma:g}")


def transfer_dir_name(overrides: dict[str, Any], episodes: int, eval_seed: int, gamma: float) -> str:
    """Folder name (inside the run) of an evaluation at other task settings, e.g.
    ``transfer_n_cats256_n_mice128_100ep_key0`` (keys sorted; ``_gamma0.9`` for gamma != 0.99)."""
    import re

    parts = "_".join(f"{k}{v}" for k, v in sorted(overrides.items()))
    parts = re.sub(r"[^A-Za-z0-9_.+-]", "-", parts)[:120]  # a safe, bounded file name
    return f"transfer_{parts}_{other_eval_dir(episodes, eval_seed, gamma)[5:]}"


def eval_settings(path: str) -> tuple[int, int, float] | None:
    """``(episodes, eval_seed, gamma)`` an eval.json was made with; None when unreadable or absent."""
    try:
        with open(path) as fh:
            meta = json.load(fh)["metadata"]
        return (meta["episodes"], meta["eval_seed"], meta.get("gamma", 0.99))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_eval_target(run_dir: str, out: str, episodes: int, eval_seed: int, gamma: float) -> None:
    """``ValueError`` when evaluating ``run_dir`` into ``out`` would replace a training run's ``eval.json``.

    Another run directory as ``out`` is refused; so is the run's own ``eval.json`` when
    it holds evaluations made another way (episodes, key set, gamma): those would be
    dropped, not merged (:func:`earlier_steps`).
    """
    is_run = os.path.exists(os.path.join(out, "config.json"))
    if is_run and os.path.realpath(out) != os.path.realpath(run_dir):
        raise ValueError(f"--out {out} is another training run's directory; its eval.json belongs to that "
                         "run: give another --out")
    path = os.path.join(out, "eval.json")
    made = eval_settings(path)
    if made is None:
        return  # nothing readable to lose
    if is_run and made != (episodes, eval_seed, gamma):
        raise ValueError(f"{path} holds the run's evaluations made with {made[0]} episodes, eval seed "
                         f"{made[1]}, gamma {made[2]}; this evaluation differs and would replace them: write "
                         "it elsewhere with --out DIR (or evaluate with the same settings to add to them)")


def earlier_steps(path: str, task_id: str, algo: str, config_hash: str, episodes: int, eval_seed: int,
                   gamma: float) -> dict[int, dict[int, dict[str, list[float]]]]:
    """Evaluation steps already in ``path`` (written during training) to keep.

    Only kept when they were made the same way (same task config hash, episodes,
    evaluation key set and gamma); the step being re-evaluated is replaced. Returns
    ``{seed: {step: metric lists}}``, empty when there is nothing compatible.
    """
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


def algo_name(run_cfg: dict[str, Any], run_dir: str) -> str:
    """Algorithm name from the run's config.json (``algo`` or ``algorithm``)."""
    for key in ("algo", "algorithm"):
        if isinstance(run_cfg.get(key), str) and run_cfg[key]:
            return run_cfg[key]
    return os.path.basename(os.path.normpath(run_dir))
