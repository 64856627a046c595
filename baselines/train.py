"""One PureJaxRL-style training loop for the whole PPO family.

Read top to bottom::

    setup = make_setup(env, "ippo", cfg, total_steps)   # static: env, networks, optimiser
    state = init(setup, key)                            # TrainState pytree (checkpointable)
    state, metrics = train_chunk(setup, state, n)       # n x train_update in a lax.scan

    train_update = rollout (lax.scan over time)
                 -> GAE (reverse lax.scan)
                 -> update_epochs x (shuffle with an explicit key -> lax.scan over minibatches)

``make_train(setup)`` returns the pure ``train(key) -> (TrainState, metrics)`` running
all updates; :func:`vmapped_chunk` jits ``train_chunk`` vmapped over seeds, which the
CLI driver calls in its only host loop. Functions take the static :class:`Setup` as
their first argument (bound with ``functools.partial``) instead of closing over it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from swarm_bench.baselines.config import AlgoConfig
from swarm_bench.baselines.gae import gae
from swarm_bench.baselines.loss import Batch, ppo_loss
from swarm_bench.baselines.parallel import Placement, constrain_minibatch, place, replicated, state_shardings
from swarm_bench.baselines.policy import ActorCritic, make_actor_critic
from swarm_bench.baselines.rollout import EnvCarry, Transition, rollout
from swarm_bench.core.wrappers import AutoReset, Batched

#: ``axis_name`` of the vmap over seeds.
SEED_AXIS = "seeds"


@dataclasses.dataclass(frozen=True, eq=False)
class Setup:
    """Everything static about a run (not traced; bound into the jitted functions).

    Attributes:
        env: ``Batched(AutoReset(task), cfg.num_envs)``.
        policy: the algorithm's :class:`ActorCritic`.
        cfg: the algorithm config.
        num_updates: updates of the whole run (``ceil(total_steps / batch_size)``).
        tx: the optax optimiser (grad-norm clip + Adam, optionally annealed).
        placement: devices the run is spread over (:mod:`.parallel`); ``None`` is the
            default single device. It changes where arrays live, never the arithmetic.
        rollout: the rollout :func:`train_update` runs, ``rollout(env, policy, params,
            carry, num_steps) -> (carry, Transition)``: the per-step critic
            (:func:`.rollout.rollout`, default) or :func:`.rollout.rollout_deferred` (the
            critic once after the scan; the trainer harness times it). Part of
            :func:`fingerprint`, so each choice compiles its own program.
    """

    env: Any
    policy: ActorCritic
    cfg: AlgoConfig
    num_updates: int
    tx: optax.GradientTransformation
    placement: Placement | None = None
    rollout: Callable = rollout

    @property
    def steps_per_update(self) -> int:
        """Env steps (of one seed) per update: ``num_envs * num_steps``."""
        return self.cfg.batch_size


@struct.dataclass
class TrainState:
    """The complete, checkpointable state of one seed's run (a pytree of arrays)."""

    params: dict
    opt_state: Any
    env: EnvCarry     # env state, current observations and the rollout key stream
    key: jax.Array    # key stream of the updates (minibatch shuffles)
    update: jax.Array  # int32: updates done so far


def num_updates_for(cfg: AlgoConfig, total_steps: int) -> int:
    """Updates needed to reach ``total_steps`` env steps per seed (at least 1)."""
    if total_steps < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    return max(1, math.ceil(total_steps / cfg.batch_size))


def make_setup(task_env, algo: str, cfg: AlgoConfig, total_steps: int) -> Setup:
    """Wrap ``task_env`` for training and build networks and optimiser for ``algo``."""
    policy = make_actor_critic(task_env, algo, cfg)
    num_updates = num_updates_for(cfg, total_steps)
    if cfg.anneal_lr:
        opt_steps = num_updates * cfg.update_epochs * cfg.num_minibatches
        lr = optax.linear_schedule(cfg.lr, 0.0, opt_steps)
    else:
        lr = cfg.lr
    tx = optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr, eps=1e-5))
    # Seeds are vmapped with axis name SEED_AXIS, so the compacted auto-reset decides
    # its branch once for all seeds (see core.wrappers.Batched).
    env = Batched(AutoReset(task_env), cfg.num_envs, sync_axis=SEED_AXIS)
    return Setup(env=env, policy=policy, cfg=cfg, num_updates=num_updates, tx=tx)


def init(setup: Setup, key: jax.Array) -> TrainState:
    """Fresh parameters, optimiser state and reset environments from one key."""
    k_params, k_env, k_roll, k_upd = jax.random.split(key, 4)
    params = setup.policy.init(k_params)
    env_state, ts = setup.env.reset(k_env)
    carry = EnvCarry(env_state, ts.obs, setup.env.global_state(env_state), k_roll)
    return TrainState(params=params, opt_state=setup.tx.init(params), env=carry, key=k_upd,
                      update=jnp.int32(0))


def advantages(setup: Setup, params: dict, carry: EnvCarry,
               traj: Transition) -> tuple[jax.Array, jax.Array]:
    """GAE advantages and returns ``[T, E, K]`` of a rollout ending in ``carry``."""
    last_value = jax.vmap(setup.policy.value, in_axes=(None, 0, 0))(params, carry.obs, carry.gs)
    return gae(traj.reward, traj.value, last_value, traj.terminated, traj.truncated,
               traj.final_value, setup.cfg.gamma, setup.cfg.gae_lambda)


def minibatch_step(setup: Setup, carry: tuple[dict, Any],
                   batch: Batch) -> tuple[tuple[dict, Any], dict[str, jax.Array]]:
    """One gradient step on one minibatch."""
    params, opt_state = carry
    grad_fn = jax.value_and_grad(functools.partial(ppo_loss, setup.policy, setup.cfg), has_aux=True)
    (loss, stats), grads = grad_fn(params, batch)
    updates, opt_state = setup.tx.update(grads, opt_state, params)
    params = optax.apply_updates(params, updates)
    stats = dict(stats, loss=loss, grad_norm=optax.tree.norm(grads))
    return (params, opt_state), stats


def epoch_step(setup: Setup, carry: tuple[dict, Any, jax.Array],
               batch: Batch) -> tuple[tuple[dict, Any, jax.Array], dict[str, jax.Array]]:
    """Shuffle the flat batch with the carried key and run one pass of minibatches."""
    params, opt_state, key = carry
    key, k_perm = jax.random.split(key)
    n = batch.obs.shape[0]
    perm = jax.random.permutation(k_perm, n)
    mb = setup.cfg.num_minibatches
    shuffled = jax.tree.map(lambda x: jnp.take(x, perm, axis=0).reshape((mb, n // mb) + x.shape[1:]), batch)
    # Data parallel: every device computes the loss of its share of each minibatch.
    shuffled = constrain_minibatch(setup.placement, shuffled)
    (params, opt_state), stats = jax.lax.scan(
        functools.partial(minibatch_step, setup), (params, opt_state), shuffled)
    return (params, opt_state, key), stats


def train_update(setup: Setup, state: TrainState, _: Any = None) -> tuple[TrainState, dict[str, jax.Array]]:
    """One PPO update: rollout, GAE, ``update_epochs`` epochs of minibatch steps."""
    cfg = setup.cfg
    carry, traj = setup.rollout(setup.env, setup.policy, state.params, state.env, cfg.num_steps)
    adv, ret = advantages(setup, state.params, carry, traj)
    flat = lambda x: x.reshape((-1,) + x.shape[2:])  # [T, E, ...] -> [T*E, ...]
    batch = Batch(obs=flat(traj.obs), gs=flat(traj.gs), action=flat(traj.action),
                  log_prob=flat(traj.log_prob), value=flat(traj.value), advantage=flat(adv),
                  returns=flat(ret))
    key, k_epochs = jax.random.split(state.key)
    (params, opt_state, _), stats = _epochs(setup, state, batch, k_epochs)
    done = jnp.logical_or(traj.terminated, traj.truncated)
    n_done = jnp.sum(done)
    metrics = {k: v.mean() for k, v in stats.items()}
    metrics.update(
        episodes=n_done.astype(jnp.int32),
        # NaN when no episode ended in this rollout; the driver averages over the rest.
        team_return=jnp.where(n_done > 0, jnp.sum(traj.episode_return) / jnp.maximum(n_done, 1), jnp.nan),
        episode_length=jnp.where(n_done > 0, jnp.sum(traj.episode_length) / jnp.maximum(n_done, 1),
                                 jnp.nan),
        # Team reward per env step (sum over agents / heads), comparable across algorithms.
        reward_per_step=jnp.mean(jnp.sum(traj.reward, axis=-1)),
        # The same, term by term (catch, step cost, shaping, ...: the task's info["reward/*"]).
        **{f"reward_per_step/{k.split('/', 1)[1]}": jnp.mean(v) for k, v in traj.reward_terms.items()},
        # Every episode that ended in this rollout, [T, E] in (time, env) order: the
        # driver logs them one by one (train_episodes.jsonl) for the paper's metric, the
        # best mean over 500 consecutive training episodes.
        episode_return_all=traj.episode_return,
        episode_done_all=done,
    )
    new_state = TrainState(params=params, opt_state=opt_state, env=carry, key=key,
                           update=state.update + 1)
    return new_state, metrics


def _epochs(setup: Setup, state: TrainState, batch: Batch,
            key: jax.Array) -> tuple[tuple[dict, Any, jax.Array], dict[str, jax.Array]]:
    """``update_epochs`` x :func:`epoch_step` in a ``lax.scan`` (same batch every epoch)."""
    def body(carry, _):
        return epoch_step(setup, carry, batch)

    return jax.lax.scan(body, (state.params, state.opt_state, key), None, length=setup.cfg.update_epochs)


def train_chunk(setup: Setup, state: TrainState, num: int,
                active: jax.Array | None = None) -> tuple[TrainState, dict[str, jax.Array]]:
    """``num`` consecutive updates in a ``lax.scan``; metrics are stacked ``[num]``.

    With ``active`` (a traced int32 ``<= num``, the same for every seed) only the first
    ``active`` updates run; the others leave the state unchanged and report zero metrics
    (drop them). One compiled program of ``num`` updates then also serves a shorter last
    chunk, so a run whose update count ``chunk_updates`` does not divide compiles its
    chunk once. The predicate is not batched over seeds, so the skipped updates cost
    nothing, and the updates that run give the same bits as the plain scan (tested).
    """
    update = functools.partial(train_update, setup)
    if active is None:
        return jax.lax.scan(update, state, None, length=num)
    zeros = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), jax.eval_shape(update, state)[1])

    def body(s: TrainState, i: jax.Array):
        return jax.lax.cond(i < active, update, lambda s: (s, zeros), s)

    return jax.lax.scan(body, state, jnp.arange(num))


def make_train(setup: Setup) -> Callable[[jax.Array], tuple[TrainState, dict[str, jax.Array]]]:
    """The pure ``train(key) -> (final TrainState, metrics [num_updates])`` of the whole run."""
    return functools.partial(train, setup)


def train(setup: Setup, key: jax.Array) -> tuple[TrainState, dict[str, jax.Array]]:
    """Initialise from ``key`` and run all ``setup.num_updates`` updates (pure, jit/vmap-able)."""
    return train_chunk(setup, init(setup, key), setup.num_updates)


def fingerprint(setup: Setup) -> tuple:
    """Hashable identity of what ``setup`` computes, so equal runs share one compilation.

    Registered tasks are identified by class chain, task id and config hash; envs
    without a config hash (built by hand) by object identity.
    """
    chain, env = [], setup.env
    while env is not None:
        chain.append(type(env).__name__)
        env = getattr(env, "__dict__", {}).get("env")
    ident = setup.env.config_hash or id(setup.env)
    return (tuple(chain), setup.env.task_id, ident, setup.policy.algo, setup.cfg, setup.num_updates,
            setup.placement, setup.rollout)


_JITTED: dict[tuple, Callable] = {}


def _jitted(setup: Setup, what: str, num: int = 0) -> Callable:
    key = (fingerprint(setup), what, num)
    if key not in _JITTED:
        if len(_JITTED) > 64:  # bound the cache in long-lived processes
            _JITTED.clear()
        init_fn = jax.vmap(functools.partial(init, setup), axis_name=SEED_AXIS)
        chunk_fn = jax.vmap(functools.partial(train_chunk, setup, num=num), axis_name=SEED_AXIS)
        if what == "padded":  # the number of updates to run is one unbatched argument
            chunk_fn = jax.vmap(lambda s, active: train_chunk(setup, s, num, active), in_axes=(0, None),
                                axis_name=SEED_AXIS)
        if setup.placement is None or setup.placement.mesh is None:
            _JITTED[key] = jax.jit(init_fn if what == "init" else chunk_fn)
        else:
            # Shardings need the TrainState structure: take it from one (abstract) seed.
            template = jax.eval_shape(init_fn, jax.eval_shape(lambda: seed_keys([0])))
            shard = state_shardings(setup.placement, template)
            if what == "init":
                # Initialise on one device, then scatter: an SPMD-partitioned reset hung on
                # simulated CPU devices (jaxlib 0.10.2), and initialisation is cheap.
                one = jax.jit(init_fn)
                _JITTED[key] = lambda keys: place(one(keys), shard)
            else:
                ins = (shard,) if what == "chunk" else (shard, replicated(setup.placement))
                _JITTED[key] = jax.jit(chunk_fn, in_shardings=ins,
                                       out_shardings=(shard, replicated(setup.placement)))
    return _JITTED[key]


def with_placement(setup: Setup, placement: Placement | None) -> Setup:
    """``setup`` spread over ``placement``'s devices (checks that the batch splits evenly)."""
    if placement is not None and placement.mesh is not None and placement.split == "envs":
        n = placement.num_devices
        if setup.cfg.num_envs % n or (setup.cfg.batch_size // setup.cfg.num_minibatches) % n:
            raise ValueError(
                f"num_envs={setup.cfg.num_envs} and the minibatch size "
                f"{setup.cfg.batch_size // setup.cfg.num_minibatches} must both be multiples of "
                f"--devices {n}; change num_envs/num_minibatches or --devices")
    return dataclasses.replace(setup, placement=placement)


def vmapped_init(setup: Setup, keys: jax.Array) -> TrainState:
    """Initialise one TrainState per seed key (leading seed axis on every leaf)."""
    return _jitted(setup, "init")(keys)


def vmapped_chunk(setup: Setup, states: TrainState, num: int,
                  active: int | None = None) -> tuple[TrainState, dict[str, jax.Array]]:
    """Jitted :func:`train_chunk` of ``num`` updates, vmapped over the seed axis.

    ``active``: run only the first ``active`` of the ``num`` updates (one program for
    every ``active``; metrics keep ``num`` entries, of which the first ``active`` count).
    """
    if active is None:
        return _jitted(setup, "chunk", int(num))(states)
    if not 0 <= active <= num:
        raise ValueError(f"active={active} must lie in 0..num={num}")
    return _jitted(setup, "padded", int(num))(states, jnp.int32(active))


def seed_keys(seeds: list[int]) -> jax.Array:
    """Training keys ``jax.random.key(seed)``, one per seed (disjoint from eval keys)."""
    return jnp.stack([jax.random.key(int(s)) for s in seeds])
