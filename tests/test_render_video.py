"""Videos and their users: MP4/GIF/PNG round trips, swarm-bench render, train --video,
load_policy as a callable, the adapters' render modes and RecordVideo."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import jax
import numpy as np
import pytest

import swarm_bench
from swarm_bench import cli
from swarm_bench.baselines import load_policy
from swarm_bench.pettingzoo import parallel_env
from swarm_bench.policies import make_policy
from swarm_bench.rendering import read_video, render, rollout, write_video
from swarm_bench.rendering.record import RecordVideo
from swarm_bench.rendering.video import STRIP_FRAMES

TINY = ["num_envs=8", "num_steps=8", "num_minibatches=2", "update_epochs=1", "hidden_size=16",
        "chunk_updates=1"]


def _frames(n: int, h: int = 48, w: int = 66) -> np.ndarray:
    """Frames whose mean brightness encodes their index (so order survives lossy codecs)."""
    base = np.linspace(20, 235, n)
    return np.stack([np.full((h, w, 3), v, np.uint8) for v in base])


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_video_decodes_back_to_the_same_number_of_frames(tmp_path, ext):
    frames = _frames(17)
    path = write_video(tmp_path / f"v{ext}", frames, fps=8)
    back = read_video(path)
    assert back.shape == frames.shape  # 66 x 48 stays (no resize to macro blocks)
    means = back.reshape(len(back), -1).mean(1)
    assert np.all(np.diff(means) > 0) and np.allclose(means, frames.reshape(17, -1).mean(1), atol=6)
    assert not list(tmp_path.glob(".tmp-*"))  # written atomically, nothing left behind


def test_png_strip_and_bad_paths(tmp_path):
    from PIL import Image

    frames = _frames(20)
    path = write_video(tmp_path / "s.png", frames)
    with Image.open(path) as im:
        assert im.size == (66 * STRIP_FRAMES, 48)
    with pytest.raises(ValueError, match=r"\.mp4, \.gif, \.png"):
        write_video(tmp_path / "x.avi", frames)
    with pytest.raises(ValueError, match="uint8"):
        write_video(tmp_path / "x.gif", frames.astype(np.float32))


def test_rollout_keeps_every_state_and_episodes_restart():
    env = swarm_bench.make("catmouse-grid-v0", max_steps=6)
    traj = rollout(env, make_policy("random", env), None, jax.random.key(3), episodes=2)
    t = np.asarray(traj.states.t)
    assert traj.lengths == [6, 6] and len(t) == 14
    np.testing.assert_array_equal(t, np.r_[np.arange(7), np.arange(7)])
    assert traj.rewards.shape == (14, env.num_agents) and np.all(traj.rewards[[0, 7]] == 0)
    frames = render(env, traj.states, rewards=traj.rewards, size=64)
    assert frames.shape == (14, 64, 96, 3)


def test_render_command_writes_a_gif_of_a_scripted_policy(tmp_path, capsys):
    out = tmp_path / "greedy.gif"
    assert cli.main(["render", "lumberjacks-grid", "max_steps=5", "--policy", "greedy", "--episodes", "2",
                     "--size", "64", "--out", str(out)]) == 0
    assert len(read_video(out)) == 2 * 6  # two episodes of 5 steps plus their reset frames
    assert "wrote" in capsys.readouterr().out
    assert cli.main(["render", "catmouse-grid", "--policy", "trained", "--out", str(out)]) == 2
    assert "needs a run directory" in capsys.readouterr().err
    assert cli.main(["render", "catmouse-grid", "--out", str(tmp_path / "x.webm")]) == 2
    assert ".mp4, .gif, .png" in capsys.readouterr().err


def _without(monkeypatch, missing: str) -> None:
    """Make ``import missing`` (and its submodules) fail inside the render extra's lazy imports."""
    import importlib

    from swarm_bench.rendering import deps

    real = importlib.import_module

    def fake(name, *a, **k):
        if name == missing or name.startswith(missing + "."):
            raise ImportError(f"No module named {missing!r}")
        return real(name, *a, **k)

    monkeypatch.setattr(deps.importlib, "import_module", fake)


@pytest.mark.parametrize("argv", [["render", "catmouse-grid", "--out", "OUT/x.mp4"],
                                  ["train", "catmouse-grid", "--video", "--out", "OUT/run", *TINY]])
def test_a_missing_mp4_writer_fails_before_any_rollout_naming_the_pip_command(tmp_path, capsys, monkeypatch,
                                                                             argv):
    from swarm_bench.rendering import episodes

    _without(monkeypatch, "imageio_ffmpeg")
    # Nothing may be rolled out or trained before the check: both would raise here.
    monkeypatch.setattr(episodes, "render_episodes", lambda *a, **k: pytest.fail("rendered before the check"))
    monkeypatch.setattr("swarm_bench.baselines.driver.start_run",
                        lambda *a, **k: pytest.fail("trained before the check"))
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "'imageio_ffmpeg', which is not installed" in err
    assert "pip install 'imageio<2.39,>=2.31' 'imageio-ffmpeg<0.9,>=0.5'" in err  # pyproject's render extra
    assert "swarm-bench[" not in err and not any(tmp_path.iterdir())


def test_stills_refuse_a_belief_panel_they_cannot_draw(tmp_path, capsys):
    out = tmp_path / "b.png"
    assert cli.main(["render", "catmouse-grid", "--belief", "--out", str(out)]) == 2
    assert "stills (.png, .svg, .pdf) do not have" in capsys.readouterr().err and not out.exists()
    assert cli.main(["render", "catmouse-grid", "--belief", "--agent", "1", "--out", str(out)]) == 2
    assert "do not have; write" in capsys.readouterr().err and not out.exists()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny ippo run on catmouse-grid trained with --video."""
    run = tmp_path_factory.mktemp("run") / "r"
    args = ["train", "catmouse-grid", *TINY, "max_steps=8", "--seeds", "2", "--steps", "128",
            "--eval-episodes", "0", "--no-progress", "--video", "--out", str(run)]
    assert cli.main(args) == 0
    return run


def test_train_video_writes_the_final_policy_rollout(trained):
    frames = read_video(trained / "rollout.mp4")
    assert frames.ndim == 4 and 2 <= len(frames) <= 9  # one episode of at most 8 steps + reset


def test_load_policy_is_a_callable_policy_matching_the_evaluation_act_fn(trained):
    policy = load_policy(trained)
    env = policy.env
    assert policy.seed == 0 and sorted(policy.params_by_seed) == [0, 1]
    state, ts = env.reset(jax.random.key(0))
    key = jax.random.key(1)
    actions = policy(ts.obs, key)
    assert actions.shape == (env.num_agents,) and actions.dtype == np.int32
    ref = policy.act_fn(policy.params, ts.obs, env.global_state(state), key)
    np.testing.assert_array_equal(actions, ref)
    batch = policy(np.stack([ts.obs] * 3), key)  # leading batch axes are mapped over
    assert batch.shape == (3, env.num_agents)
    np.testing.assert_array_equal(batch[1], actions)
    other = load_policy(trained, seed=1)
    assert other.seed == 1 and other.params is other.params_by_seed[1]
    env2, act_fn, params, step = policy  # the older 4-tuple still unpacks
    assert env2 is env and act_fn is policy.act_fn and step == policy.step > 0
    with pytest.raises(ValueError, match="expected"):
        policy(ts.obs[:, :3], key)
    with pytest.raises(ValueError, match="not trained"):
        load_policy(trained, seed=7)


def test_render_command_on_a_run_directory(trained, tmp_path):
    out = tmp_path / "trained.png"
    assert cli.main(["render", str(trained), "--out", str(out)]) == 0  # a still: no --size (refused)
    assert out.stat().st_size > 0


@pytest.mark.parametrize("task_id", ["catmouse-grid-v0", "catmouse-continuous-v0"])
def test_adapters_rgb_array_is_the_shared_renderer(task_id):
    genv = gymnasium.make(swarm_bench.registry.resolve(task_id).gym_id, render_mode="rgb_array")
    genv.reset(seed=0)
    frame = genv.render()
    inner = genv.unwrapped
    np.testing.assert_array_equal(frame, render(inner.env, inner._state)[0])
    penv = parallel_env(task_id, render_mode="rgb_array")
    penv.reset(seed=0)
    assert penv.render().shape == frame.shape


def test_human_mode_without_a_display_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display, and there is none"):
        gymnasium.make("swarm_bench/CatMouseGrid-v0", render_mode="human")
    with pytest.raises(ValueError, match="needs a display, and there is none"):
        parallel_env("catmouse-continuous-v0", render_mode="human")
    # Checkers open every listed mode, so headless instances do not list "human".
    assert parallel_env("catmouse-grid-v0").metadata["render_modes"] == ["ansi", "rgb_array"]
    genv = gymnasium.make("swarm_bench/CatMouseGrid-v0").unwrapped
    assert genv.metadata["render_modes"] == ["ansi", "rgb_array"]


def test_record_video_without_moviepy_writes_each_triggered_episode(tmp_path):
    env = gymnasium.make("swarm_bench/CatMouseGrid-v0", render_mode="rgb_array", max_steps=4)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda i: i in (0, 2), name_prefix="cm")
    for ep in range(3):
        env.reset(seed=ep)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            done = term or trunc
    env.close()
    assert sorted(p.name for p in tmp_path.glob("*.mp4")) == ["cm-episode-0.mp4", "cm-episode-2.mp4"]
    assert len(read_video(tmp_path / "cm-episode-0.mp4")) == 5  # reset frame + 4 steps


def test_human_mode_with_a_display_draws_each_step_into_a_matplotlib_figure():
    # A display is claimed, but matplotlib draws off screen (Agg), so this runs headless.
    code = ("import warnings, gymnasium, numpy as np, swarm_bench\n"
            "warnings.simplefilter('ignore')\n"
            "from swarm_bench.rendering import render\n"
            "env = gymnasium.make('swarm_bench/CatMouseGrid-v0', render_mode='human')\n"
            "env.reset(seed=0); env.step(env.action_space.sample())\n"
            "u = env.unwrapped\n"
            "shown = np.asarray(u._window._image.get_array())\n"
            "print('SAME', np.array_equal(shown, render(u.env, u._state)[0]))\n"
            "env.close(); print('CLOSED', u._window is None)\n")
    env = dict(os.environ, DISPLAY=":99", MPLBACKEND="agg")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert "SAME True" in out.stdout and "CLOSED True" in out.stdout, out.stdout + out.stderr[-2000:]
