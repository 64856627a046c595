"""VMAS, the vectorised 2-D multi-agent simulator with collisions, as a peer of catmouse-continuous-v1.

Issue 32 asks for a peer that a user would pick for sound collisions, run in the same command as
v1 and MPE (``bench_v1 --vmas``). VMAS 1.5.2 (PyTorch) ships its MPE ``simple_tag`` port with
rigid-body collisions: ``n`` adversaries (radius 0.075 m, the cats), ``m`` good agents (0.05 m,
the mice) and 2 landmarks (0.2 m) in a [-1, 1]^2 arena, continuous actions. This measures, for
one size and batch:

- ``rate``: env-steps/s of ``env.step`` under uniform random actions in each agent's
  ``u_range`` (best of ``--reps`` timed loops of ``--steps`` steps, after a warm-up loop), the
  rewards summed each step so nothing is skipped; no reset (simple_tag never ends by itself);
- the overlap of the bodies, as ``bench_v1`` measures MPE's: per agent and step the deepest
  overlap with any other body (agents and landmarks), ``r_i + r_j - |p_i - p_j|`` in metres;
  ``vmas_max_overlap_m`` is its maximum and ``vmas_frac_agent_steps_overlap_gt_20pct`` the share
  of agent-steps where it exceeds 20% of the smaller radius (0.05 m), over a separate untimed
  rollout of the same length.

It imports only torch, numpy and vmas (not swarm_bench or JAX), so it runs in a separate virtual
environment or process; ``bench_v1`` runs it as a subprocess and reads its last JSON line::

    python swarm_bench/benchmarks/vmas_peer.py --cats 16 --mice 8 --batch 4096 --device cuda

On a CPU it runs too (toy sizes only: VMAS steps agents in Python loops over entities).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

#: The share of the smaller body radius past which an overlap counts (bench_v1's MPE measure).
OVERLAP_BAR = 0.2
#: The smaller body radius of simple_tag (good agents), m.
SMALL_RADIUS = 0.05


def make_env(n_cats: int, n_mice: int, batch: int, device: str, seed: int = 0):
    """VMAS ``simple_tag`` with ``n_cats`` adversaries, ``n_mice`` good agents, 2 landmarks."""
    import vmas

    return vmas.make_env("simple_tag", num_envs=batch, device=device, continuous_actions=True, seed=seed,
                         num_good_agents=n_mice, num_adversaries=n_cats, num_landmarks=2)


def random_actions(env, generator):
    """One uniform random action per agent, ``[batch, 2]`` each within its ``u_range``."""
    import torch

    out = []
    for agent in env.agents:
        u = torch.rand((env.num_envs, 2), generator=generator, device=env.device) * 2.0 - 1.0
        out.append(u * float(agent.u_range))
    return out


def deepest_overlap(env):
    """``[batch, n_agents]`` deepest overlap (m) of each agent with any other body (agents and
    landmarks), clipped at 0."""
    import torch

    bodies = list(env.world.agents) + list(env.world.landmarks)
    pos = torch.stack([b.state.pos for b in bodies], dim=1)                        # [B, E, 2]
    rad = torch.tensor([b.shape.radius for b in bodies], device=pos.device)       # [E]
    na = len(env.world.agents)
    d = torch.linalg.norm(pos[:, :na, None, :] - pos[:, None, :, :], dim=-1)      # [B, na, E]
    ov = rad[:na, None] + rad[None, :] - d
    ov = ov - torch.eye(na, len(bodies), device=pos.device) * 1e9                 # not with itself
    return torch.clamp(ov.max(dim=2).values, min=0.0)


def measure(n_cats: int, n_mice: int, batch: int, steps: int, reps: int, device: str, seed: int = 0) -> dict:
    """Speed and overlap of VMAS simple_tag at one size (module docstring); a JSON-ready dict."""
    import torch
    import vmas

    env = make_env(n_cats, n_mice, batch, device, seed)
    env.reset()
    gen = torch.Generator(device=env.device)
    gen.manual_seed(seed + 1)
    sync = torch.cuda.synchronize if str(env.device).startswith("cuda") else (lambda: None)

    def loop():
        acc = torch.zeros((), device=env.device)
        for _ in range(steps):
            _, rews, _, _ = env.step(random_actions(env, gen))
            acc = acc + sum(r.sum() for r in rews)
        sync()
        return float(acc)

    loop()                                            # warm-up (allocator, caches)
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        loop()
        best = min(best, time.perf_counter() - t)
    env.reset()
    worst, deep = 0.0, 0
    for _ in range(steps):
        env.step(random_actions(env, gen))
        ov = deepest_overlap(env)
        worst = max(worst, float(ov.max()))
        deep += int((ov / SMALL_RADIUS > OVERLAP_BAR).sum())
    return {"who": "vmas", "cats": n_cats, "mice": n_mice, "batch": batch, "steps": steps,
            "rate": batch * steps / best, "vmas_max_overlap_m": worst,
            "vmas_frac_agent_steps_overlap_gt_20pct": deep / (batch * steps * (n_cats + n_mice)),
            "device": str(env.device), "torch": torch.__version__, "vmas": getattr(vmas, "__version__", "?")}


def main(argv: list[str] | None = None) -> int:
    """Measure one size; print one JSON line (or one with ``error``, exit status 1)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cats", type=int, default=16)
    p.add_argument("--mice", type=int, default=8)
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--device", default="cuda", help="torch device: cuda or cpu")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    try:
        row = measure(a.cats, a.mice, a.batch, a.steps, a.reps, a.device, a.seed)
    except Exception as e:  # noqa: BLE001  (one line the caller can read, not a traceback only)
        print(json.dumps({"who": "vmas", "cats": a.cats, "mice": a.mice, "batch": a.batch,
                          "error": f"{type(e).__name__}: {e}"[:600]}), flush=True)
        return 1
    print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
