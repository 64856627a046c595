"""catmouse-continuous-v1's physics bookkeeping (issue 32): the spawn's fallback pick, the solver
counters in ``info``, Warp's printing switched off, and the memory estimate. Cheap: no MJX step
is compiled (the step is only traced)."""

from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_bench
from swarm_bench.benchmarks.bench_v1 import fit_batch
from swarm_bench.envs.catmouse_continuous import contact


def test_spawn_fallback_is_the_argmax_over_all_draws():
    """Entities that no round places take, of all their draws (rounds in order), the first one
    with the largest slack against the placed ones: the scan over rounds gives exactly the pick
    of one argmax over every draw at once (the old, memory-hungry formula, recomputed here)."""
    e, cands = 12, 8
    full = jnp.full((e, e), 0.5) * (1 - jnp.eye(e))          # too much clearance for a 1 m box
    relaxed = jnp.full((e, e), 0.35) * (1 - jnp.eye(e))
    bound = jnp.full((e,), 0.1)
    key = jax.random.key(1)
    pos, placed = jax.jit(lambda k: contact._spawn(k, full, bound, 1.0, cands, 3, relaxed, 2,
                                                   groups=(4,)))(key)
    pos, placed = np.asarray(pos), np.asarray(placed)
    assert (~placed).sum() >= 2                             # the fallback is exercised
    plan = 2 * 3 + 2                                        # rounds: 2 groups x 3, then 2 relaxed
    u = np.asarray(jax.random.uniform(key, (plan, e, cands, 2)))
    cand = 0.1 + u * (1.0 - 0.2)                            # the spawn's draws [P, E, C, 2]
    allc = np.moveaxis(cand, 0, 1).reshape(e, plan * cands, 2)
    d2 = ((allc[:, :, None, :] - pos[placed][None, None]) ** 2).sum(-1)          # [E, P*C, placed]
    slack = (d2 - (np.asarray(relaxed) ** 2)[:, None, placed]).min(axis=2)
    best = allc[np.arange(e), np.argmax(slack, axis=1)]
    np.testing.assert_allclose(pos[~placed], best[~placed], rtol=0, atol=1e-6)


def test_physics_info_decodes_warps_overflow_bits():
    """Warp's sticky per-world overflow bitmask becomes three 0/1 counters; other bits (for
    example CCD) count as none of them; MJX-JAX reports zeros."""
    def info(impl, bits):
        d = types.SimpleNamespace(_impl=types.SimpleNamespace(overflow=jnp.int32(bits)))
        return {k: int(v) for k, v in contact.CatMouseContact.physics_info(
            types.SimpleNamespace(impl=impl), d).items()}

    assert info("warp", 0) == {"solver_iter_limit": 0, "solver_ls_limit": 0, "contact_overflow": 0}
    assert info("warp", contact.WARP_ITERATIONS) == {"solver_iter_limit": 1, "solver_ls_limit": 0,
                                                     "contact_overflow": 0}
    both = contact.WARP_ITERATIONS | contact.WARP_LS_ITERATIONS | (1 << 3)      # + narrowphase overflow
    assert info("warp", both) == {"solver_iter_limit": 1, "solver_ls_limit": 1, "contact_overflow": 1}
    assert info("warp", 1 << 4) == {"solver_iter_limit": 0, "solver_ls_limit": 0, "contact_overflow": 0}
    assert info("jax", both) == dict.fromkeys(contact.PHYSICS_INFO, 0)


@pytest.fixture(scope="module")
def small():
    return swarm_bench.make("catmouse-continuous-v1", n_cats=3, n_mice=2, impl="jax")


def test_reset_and_step_carry_the_physics_counters(small):
    state, ts = jax.jit(small.reset)(jax.random.key(0))
    assert all(int(ts.info[k]) == 0 for k in contact.PHYSICS_INFO)
    _, ts2 = jax.eval_shape(small.step, state, jnp.zeros(small.action_shape))   # traced, not compiled
    for k in contact.PHYSICS_INFO:
        assert ts2.info[k].shape == () and ts2.info[k].dtype == jnp.int32


def test_memory_estimate_parts_and_growth(small):
    """The estimate adds up, grows with the scene (the spawn's part faster than the entities:
    its distances are entities squared) and the benchmark's batch pick stays within the share
    of memory it is given."""
    big = swarm_bench.make("catmouse-continuous-v1", n_cats=64, n_mice=32, arena_size=6.0, impl="jax")
    e_small, e_big = small.memory_per_env(), big.memory_per_env()
    for e in (e_small, e_big):
        assert e["total"] == e["physics"] + e["reset"] + e["obs"]
        assert e["physics"] == contact.DATA_LIVE * e["data"]
    ent = lambda env: env.n_obstacles + env.num_agents + env.n_mice  # noqa: E731
    assert e_big["reset"] / e_small["reset"] > (ent(big) / ent(small)) ** 1.5
    assert e_big["data"] > e_small["data"] > 0
    b = fit_batch(e_big["total"], 80 * 2**30)
    assert b & (b - 1) == 0 and b * e_big["total"] <= 0.6 * 80 * 2**30 < 2 * b * e_big["total"]
    assert fit_batch(10**12, 10**9) == 1


def test_warp_printing_is_turned_off_and_nothing_else_changes():
    """warp_quiet sets the Warp options' warn_overflow to 0 and keeps every other field.

    Checked on stand-ins with the same nested ``replace`` shape as an MJX Warp model
    (``model.opt._impl.warn_overflow``), so it runs where warp-lang is not installed (CI);
    the Warp model itself is exercised by scripts/gpu/bench.sh on the GPU machine."""
    import dataclasses

    @dataclasses.dataclass(frozen=True)
    class _Node:
        fields: dict

        def replace(self, **kw):
            return _Node({**self.fields, **kw})

        def __getattr__(self, name):
            try:
                return self.__dict__["fields"][name]
            except KeyError:
                raise AttributeError(name) from None

    impl = _Node({"warn_overflow": 7, "iterations": 1})
    model = _Node({"opt": _Node({"_impl": impl, "timestep": 0.025}), "nbody": 25})
    quiet = contact.warp_quiet(model)
    assert quiet.opt._impl.warn_overflow == 0
    assert quiet.opt._impl.iterations == 1 and quiet.opt.timestep == 0.025 and quiet.nbody == 25
    assert model.opt._impl.warn_overflow == 7  # the input is not changed
