"""From a policy to a video or a still in one call: roll out, draw, encode (``swarm-bench render``)."""

from __future__ import annotations

import time
from typing import Any


def render_episodes(env, act_fn, params, out: str, episodes: int = 1, seed: int = 0, agent: int | None = None,
                    size: int = 480, fps: float = 10.0, max_steps: int | None = None) -> dict[str, Any]:
    """Roll out ``episodes`` episodes, render and write them to ``out``; returns timings.

    ``act_fn(params, obs, global_state, key)`` acts (a trained policy's or a scripted
    one's, ``params=None``); ``seed`` picks the initial states, ``agent`` draws that
    agent's belief beside the truth, ``size`` is the board side in pixels and the format
    follows ``out``'s extension (:func:`~swarm_bench.rendering.video.write_video`).
    ``.png``, ``.svg`` and ``.pdf`` are stills in the paper style
    (:func:`~swarm_bench.rendering.still.write_still`: evenly spaced states, one legend;
    the truth only: ``agent`` with a still is a ``ValueError``);
    ``.mp4`` and ``.gif`` are videos of every frame.
    Shared by ``swarm-bench render`` and ``swarm-bench train --video``. The dict holds
    ``frames``, ``rollout_s``, ``render_s`` and ``write_s`` (wall-clock seconds) and the
    episode ``lengths``.
    """
    import jax

    from swarm_bench.rendering import render, rollout, write_video
    from swarm_bench.rendering.deps import check_output
    from swarm_bench.rendering.still import STILL_FORMATS, write_still

    ext = check_output(out)  # the format and its writer packages, before minutes of work
    still = ext in STILL_FORMATS
    if still and agent is not None:
        # A still draws the truth only; drawing it without the belief asked for would drop it silently.
        raise ValueError(f"--agent draws a belief panel, which stills ({', '.join(STILL_FORMATS)}) do not "
                         "have; write a .mp4 or .gif to see the belief beside the truth")
    t0 = time.perf_counter()
    traj = rollout(env, act_fn, params, jax.random.key(seed), episodes=episodes, max_steps=max_steps)
    t1 = time.perf_counter()
    if still:
        from swarm_bench.rendering.frames import to_host

        host, _ = to_host(env, traj.states, traj.rewards)
        t2 = time.perf_counter()
        write_still(out, env, host)
        return {"frames": len(host.t), "rollout_s": t1 - t0, "render_s": t2 - t1,
                "write_s": time.perf_counter() - t2, "lengths": traj.lengths}
    frames = render(env, traj.states, rewards=traj.rewards, agent=agent, size=size)
    t2 = time.perf_counter()
    write_video(out, frames, fps=fps)
    return {"frames": len(frames), "rollout_s": t1 - t0, "render_s": t2 - t1,
            "write_s": time.perf_counter() - t2, "lengths": traj.lengths}
