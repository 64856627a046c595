"""Typed, frozen hyper-parameters of the PPO-family baselines.

One :class:`AlgoConfig` class serves all four algorithms; each algorithm's defaults live
in ``baselines/configs/<algo>.toml`` (read by :func:`algo_config`), and command-line
``key=value`` overrides are validated by :func:`swarm_bench.core.config.apply_overrides`.

Paper values (see ``docs``/the paper, Section 2): 2 hidden layers of 128 tanh units for
PPO/IPPO, one layer of 64 for MAPPO, entropy coefficient 0.1, clip 0.2, gamma 0.99,
GAE lambda 0.95, 4 epochs (MAPPO 15). The paper trained one episode at a time; we
collect ``num_envs x num_steps`` transitions per update instead. Learning rates (the
``configs/*.toml`` files, which override the class default below): 3e-4 for PPO and
PPO-joint (the paper's code), 5e-4 for IPPO and IPPO-Belief (the paper's code used 1e-4,
which learnt slower per env step with our batched updates), 5e-4 annealed linearly to 0
for MAPPO (the paper's code: 5e-4, decaying).

Deviation: the paper's entropy coefficient 0.1 is kept for categorical heads
(``ent_coef``); diagonal-Gaussian heads use ``ent_coef_continuous`` = 0.01. A Gaussian's
entropy grows without bound with its log-std, and with 0.1 IPPO on
``catmouse-continuous-v0`` (defaults, 2 seeds, 30M steps, H200) stayed at a team return
of -36.2 (random -40, greedy chase -28.4) while 0.01 reached -21.6 (both seeds above
greedy).
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from typing import Any

from swarm_bench.core.config import apply_overrides, param

#: Algorithm name -> (actor input, critic input, belief-wrapped task).
#: "local": each agent's own observation; "global": the env's global state.
ALGORITHMS: dict[str, tuple[str, str, bool]] = {
    "ppo": ("global", "global", False),
    "ppo-joint": ("global", "global", False),
    "ippo": ("local", "local", False),
    "ippo-belief": ("local", "local", True),
    "mappo": ("local", "global", False),
}

#: Algorithms whose actor has ONE categorical head over the joint action space A^n (the
#: paper's centralised PPO) instead of one head per agent; discrete tasks only.
JOINT_ACTION_ALGORITHMS = frozenset({"ppo-joint"})

#: Default env steps per seed of a run that names none (``swarm-bench train`` without
#: ``--steps``): 30M on an accelerator (about 90 s for catmouse-continuous on an H200, most
#: of it compilation), 1M on CPU. See :func:`.run.default_total_steps`.
DEFAULT_STEPS_ACCEL = 30_000_000
DEFAULT_STEPS_CPU = 1_000_000

#: Largest joint action space ``A^n`` a joint-action actor accepts: its output layer has
#: ``A^n`` units (9^5 = 59,049 fits, 9^6 does not).
MAX_JOINT_ACTIONS = 1 << 16


@dataclass(frozen=True)
class AlgoConfig:
    """Hyper-parameters of one PPO-family run (all algorithms share the fields)."""

    lr: float = param(3e-4, lo=1e-7, hi=1.0, doc="Adam learning rate")
    anneal_lr: bool = param(False, doc="linearly anneal the learning rate to 0 over the run")
    num_envs: int = param(0, lo=1, hi=1 << 20, allow=(0,),
                          doc="parallel environments per seed; 0 = auto (1024 on a GPU/TPU, 64 on CPU)")
    num_steps: int = param(32, lo=1, hi=100_000, doc="rollout length per environment per update")
    update_epochs: int = param(4, lo=1, hi=1000, doc="passes over each rollout")
    num_minibatches: int = param(4, lo=1, hi=1 << 20, doc="minibatches per epoch")
    gamma: float = param(0.99, lo=0.0, hi=1.0, doc="discount factor")
    gae_lambda: float = param(0.95, lo=0.0, hi=1.0, doc="GAE lambda")
    clip_eps: float = param(0.2, lo=0.0, hi=10.0, doc="PPO ratio clip (also used for value clipping)")
    # Off by default: returns are not normalised, and a clip of clip_eps = 0.2 in raw return
    # units would let the critic move only 0.2 per update towards returns of tens.
    clip_value: bool = param(False, doc="clip the value loss around the old value estimate (by clip_eps)")
    ent_coef: float = param(0.1, lo=0.0, hi=100.0, doc="entropy bonus coefficient (categorical heads)")
    ent_coef_continuous: float = param(0.01, lo=0.0, hi=100.0,
                                       doc="entropy bonus coefficient of diagonal-Gaussian heads")
    vf_coef: float = param(0.5, lo=0.0, hi=100.0, doc="value loss coefficient")
    max_grad_norm: float = param(0.5, lo=1e-6, hi=1e6, doc="global gradient-norm clip")
    norm_adv: bool = param(True, doc="normalise advantages per minibatch")
    hidden_layers: int = param(2, lo=1, hi=16, doc="hidden layers of actor and critic")
    hidden_size: int = param(128, lo=1, hi=65536, doc="units per hidden layer")
    activation: str = param("tanh", choices=("tanh", "relu"), doc="hidden activation")
    init_log_std: float = param(0.0, lo=-10.0, hi=5.0, doc="initial Gaussian log-std (continuous)")
    shared_params: bool = param(True, doc="decentralised actors (and IPPO critics) share parameters")
    agent_id: bool = param(True, doc="append a one-hot agent id to local inputs when sharing parameters "
                                     "(default false on tasks whose observation is size-invariant, e.g. "
                                     "catmouse-swarm: an id would tie the policy to one swarm size)")
    chunk_updates: int = param(10, lo=1, hi=1_000_000,
                               doc="updates per jitted train_chunk call (progress/checkpoint granularity)")

    def check(self) -> None:
        """Cross-field rule: the rollout must split into equal minibatches."""
        batch = self.num_envs * self.num_steps
        if batch % self.num_minibatches:
            raise ValueError(
                f"num_envs*num_steps = {self.num_envs}*{self.num_steps} = {batch} is not divisible "
                f"by num_minibatches={self.num_minibatches}; change one of these keys"
            )

    @property
    def hidden(self) -> tuple[int, ...]:
        """Hidden layer widths as a tuple."""
        return (self.hidden_size,) * self.hidden_layers

    @property
    def batch_size(self) -> int:
        """Transitions per update and seed (``num_envs * num_steps``)."""
        return self.num_envs * self.num_steps


def check_algo(algo: str) -> None:
    """Raise ``ValueError`` listing the algorithms when ``algo`` is unknown."""
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHMS)}")


def default_overrides(algo: str) -> dict[str, Any]:
    """The per-algorithm defaults from ``configs/<algo>.toml`` (a plain dict)."""
    check_algo(algo)
    from importlib.resources import files

    text = files("swarm_bench.baselines").joinpath("configs", f"{algo}.toml").read_text()
    return dict(tomllib.loads(text).get("params", {}))


def algo_config(algo: str, overrides: dict[str, Any] | None = None) -> AlgoConfig:
    """Resolved config of ``algo``: class defaults <- TOML defaults <- ``overrides``."""
    cfg = apply_overrides(AlgoConfig(), default_overrides(algo), owner=f"{algo} (configs/{algo}.toml)")
    cfg = apply_overrides(cfg, overrides or {}, owner=algo)
    if cfg.num_envs == 0:
        cfg = apply_overrides(cfg, {"num_envs": auto_num_envs()}, owner=algo)
    return cfg


def task_defaults(env: Any) -> dict[str, Any]:
    """Algorithm defaults that follow from the task ``env`` (below the user's overrides).

    A task whose observation means the same at every swarm size (``env.obs_size_invariant``:
    catmouse-swarm, catmouse-continuous with ``obs=local``) trains without a one-hot agent id
    (``agent_id=false``): the id's length is the number of agents, so with it the policy could
    never be evaluated at another size (``swarm-bench eval RUN --override n_cats=...``), the
    transfer these tasks exist for. ``agent_id=true`` given explicitly still wins.
    """
    return {"agent_id": False} if getattr(env, "obs_size_invariant", False) else {}


def auto_num_envs() -> int:
    """``num_envs`` when set to 0: 1024 on an accelerator (throughput), 64 on CPU (more updates)."""
    import jax

    return 64 if jax.default_backend() == "cpu" else 1024


def algo_keys() -> list[str]:
    """Names of all algorithm config keys."""
    return [f.name for f in dataclasses.fields(AlgoConfig)]
