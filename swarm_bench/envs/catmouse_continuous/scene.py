"""Compose the MJCF scene of catmouse-continuous: one arena, N cats, M mice.

The parts live in ``models/`` (``arena.xml``, ``cat.xml``, ``mouse.xml``) and are joined with
``mujoco.MjSpec``: each cat and mouse body is attached to the arena's world body with a
prefix (``cat3/``, ``mouse0/``). Every body sits at the origin, so the values of its two slide
joints are its absolute (x, y) position in metres. The composed model is a plain
``mujoco.MjModel``: open it in the MuJoCo viewer with ``mujoco.MjModel.from_xml_string(
build_spec(...).to_xml())`` or use it in MJX through ``mjx.put_model``.

Joint/actuator order (checked by :func:`layout`): ``qpos = [cat0 x, cat0 y, cat1 x, ...,
mouse0 x, mouse0 y, ...]``; ``ctrl = [cat0 fx, cat0 fy, cat1 fx, ...]``.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from swarm_bench.resources import models_dir

#: Mass of a cat in kg (set in models/cat.xml); the drag coefficient is derived from it.
CAT_MASS = 1.0


@dataclasses.dataclass(frozen=True)
class SceneParams:
    """Geometry and dynamics the scene is built from (SI units).

    Attributes:
        n_cats, n_mice: number of bodies of each kind.
        arena_size: side L of the square arena [0, L]^2, metres.
        cat_radius, mouse_radius: sphere radii, metres.
        cat_max_speed: terminal speed of a cat under full force, m/s.
        cat_response_time: m / damping, seconds (time constant of reaching full speed).
        timestep: physics timestep, seconds (control step / substeps).
    """

    n_cats: int
    n_mice: int
    arena_size: float = 4.0
    cat_radius: float = 0.1
    mouse_radius: float = 0.075
    cat_max_speed: float = 1.0
    cat_response_time: float = 0.2
    timestep: float = 0.1


def _load(name: str) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(models_dir() / name))


def build_spec(p: SceneParams) -> mujoco.MjSpec:
    """The composed ``mujoco.MjSpec`` for ``p`` (call ``.compile()`` for an ``MjModel``)."""
    spec = _load("arena.xml")
    spec.option.timestep = p.timestep
    half = p.arena_size / 2.0
    # Resize floor and the four visual walls to the arena side.
    floor = spec.geom("floor")
    floor.pos = [half, half, 0.0]
    floor.size = [half, half, 0.1]
    t = 0.05
    for name, pos, size in (
        ("wall_xlo", [-t, half, 0.1], [t, half + 2 * t, 0.1]),
        ("wall_xhi", [p.arena_size + t, half, 0.1], [t, half + 2 * t, 0.1]),
        ("wall_ylo", [half, -t, 0.1], [half + 2 * t, t, 0.1]),
        ("wall_yhi", [half, p.arena_size + t, 0.1], [half + 2 * t, t, 0.1]),
    ):
        g = spec.geom(name)
        g.pos, g.size = pos, size
    spec.camera("top").pos = [half, half, 1.5 * p.arena_size]

    damping, gear = cat_motor(p.cat_max_speed, p.cat_response_time)
    for i in range(p.n_cats):
        part = _load("cat.xml")
        body = part.body("cat")
        body.pos = [0.0, 0.0, p.cat_radius]
        body.geoms[0].size = [p.cat_radius, 0, 0]
        for j in body.joints:
            j.damping = [damping, 0.0, 0.0]
        for a in part.actuators:
            a.gear = [gear, 0, 0, 0, 0, 0]
        spec.worldbody.add_frame().attach_body(body, f"cat{i}/", "")
    for k in range(p.n_mice):
        part = _load("mouse.xml")
        body = part.body("mouse")
        body.pos = [0.0, 0.0, p.mouse_radius]
        body.geoms[0].size = [p.mouse_radius, 0, 0]
        spec.worldbody.add_frame().attach_body(body, f"mouse{k}/", "")
    return spec


def cat_motor(cat_max_speed: float, cat_response_time: float) -> tuple[float, float]:
    """``(damping N s/m, gear N at |ctrl| = 1)`` of a cat's slide joints and motors: the
    damping gives the response time ``CAT_MASS / damping``, the gear the terminal speed
    ``gear / damping = cat_max_speed`` (m/s) under full control."""
    damping = CAT_MASS / cat_response_time
    return damping, cat_max_speed * damping


def build_model(p: SceneParams) -> mujoco.MjModel:
    """Compile the composed scene into a plain ``mujoco.MjModel``."""
    m = build_spec(p).compile()
    layout(m, p.n_cats, p.n_mice)  # fail early if the order is not the documented one
    return m


def layout(m: mujoco.MjModel, n_cats: int, n_mice: int) -> dict[str, np.ndarray]:
    """Ids of the scene's joints and actuators, checked against the documented order.

    Returns ``cat_qpos [n_cats, 2]``, ``mouse_qpos [n_mice, 2]`` (qpos = qvel addresses; slide
    joints have one of each) and ``cat_ctrl [n_cats, 2]`` actuator ids.
    """
    def jadr(name: str) -> int:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise RuntimeError(f"composed scene lacks joint {name!r}")
        return int(m.jnt_qposadr[jid])

    def aid(name: str) -> int:
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if a < 0:
            raise RuntimeError(f"composed scene lacks actuator {name!r}")
        return a

    cat_q = np.array([[jadr(f"cat{i}/x"), jadr(f"cat{i}/y")] for i in range(n_cats)], np.int32)
    mouse_q = np.array([[jadr(f"mouse{k}/x"), jadr(f"mouse{k}/y")] for k in range(n_mice)], np.int32)
    cat_u = np.array([[aid(f"cat{i}/fx"), aid(f"cat{i}/fy")] for i in range(n_cats)], np.int32)
    want_q = np.arange(2 * (n_cats + n_mice), dtype=np.int32)
    if not np.array_equal(np.concatenate([cat_q.ravel(), mouse_q.ravel()]), want_q) or m.nq != m.nv:
        raise RuntimeError("composed scene has an unexpected joint order; expected cats then mice")
    if not np.array_equal(cat_u.ravel(), np.arange(2 * n_cats)) or m.nu != 2 * n_cats:
        raise RuntimeError("composed scene has an unexpected actuator order")
    return {"cat_qpos": cat_q, "mouse_qpos": mouse_q, "cat_ctrl": cat_u}


def main(argv: list[str] | None = None) -> int:
    """Write the composed scene of a task variant to an MJCF file for MuJoCo's viewer.

    ``python -m swarm_bench.envs.catmouse_continuous.scene --out scene.xml n_cats=3``, then
    ``python -m mujoco.viewer --mjcf scene.xml``. Overrides are the task's, validated.
    """
    import argparse

    import swarm_bench
    from swarm_bench.core.config import parse_cli_overrides
    from swarm_bench.core.io import atomic_write_text

    p = argparse.ArgumentParser(prog="python -m swarm_bench.envs.catmouse_continuous.scene")
    p.add_argument("--out", required=True, help="MJCF file to write")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="task overrides, e.g. n_cats=3")
    args = p.parse_args(argv)
    env = swarm_bench.make("catmouse-continuous", **parse_cli_overrides(args.overrides))
    xml = build_spec(env.scene_params).to_xml()
    mujoco.MjModel.from_xml_string(xml)  # fail here, not in the viewer, if it does not load
    atomic_write_text(args.out, xml)
    print(f"wrote {args.out}: {env.scene_params.n_cats} cats, {env.scene_params.n_mice} mice")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
