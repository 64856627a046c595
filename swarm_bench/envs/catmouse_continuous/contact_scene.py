"""MJCF scene of catmouse-continuous-v1: v0's arena, cats and mice, with real contacts.

Built on :func:`scene.build_spec` (the v0 composition, unchanged) and then edited:

- contacts and the constraint stage are enabled; every cat and mouse sphere collides
  (``contype=conaffinity=1``, ``condim=1``: frictionless normal contacts, the cheapest kind);
- four invisible collision **planes** are added on the arena's sides (normals inward);
  plane-sphere is MuJoCo's cheapest collision test; the v0 wall boxes stay visual only;
- every body centre sits at the same height ``body_z`` so sphere-sphere contact normals lie
  in the plane of motion (v0 rests each sphere on the floor instead);
- each mouse gets two ``velocity`` actuators (force ``kv * (ctrl - qvel)``, clipped to
  ``+-mouse_max_force``): the scripted evasion sets a desired velocity and the mouse can only
  push with bounded force, so cats and walls can pin it;
- ``n_obstacles`` mocap bodies hold one sphere of radius ``obstacle_max_radius`` each. Static
  geoms live in the model, which MJX keeps fixed, so per-episode placement goes through
  ``mjx.Data.mocap_pos``. Per-episode *size* uses the sphere's height: a sphere of radius R
  whose centre is ``dz`` above the plane of body centres cuts that plane in a disc of radius
  ``rho = sqrt(R^2 - dz^2)`` (see :func:`obstacle_dz`). Obstacles do not collide with walls
  or each other (``contype=0``): both are static.

Static geoms (planes and obstacles) only have ``conaffinity``, bodies both bits, so the only
candidate pairs are body-body and body-static.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from swarm_bench.envs.catmouse_continuous.scene import SceneParams, build_spec


@dataclasses.dataclass(frozen=True)
class ContactParams:
    """Contact-physics settings added to :class:`SceneParams` (SI units).

    Attributes:
        n_obstacles: number of obstacle mocap bodies.
        obstacle_max_radius: radius R of each obstacle sphere, m (largest footprint).
        mouse_mass: kg; mouse_response_time: mass / kv of the velocity servo, s.
        mouse_max_force: bound on each mouse actuator's force, N.
        mouse_max_speed: ctrl range of the mouse servos, m/s.
        margin: contact margin of every body geom, m. MuJoCo (C, MJX-JAX, Warp) adds the two
            geoms' margins: bodies rest ``2 margin`` apart, ``margin`` off a wall or obstacle.
        solref: (timeconst s, dampratio) of every contact (bodies, walls, obstacles).
        solimp: (dmin, dmax, width m, midpoint, power) impedance of every contact.
        iterations, ls_iterations: solver iterations; solver: "Newton" or "CG".
        refsafe: keep MuJoCo's guard that raises a contact time constant below 2 x timestep to
            2 x timestep (False: the configured solref holds, stiffer at large timesteps).
    """

    n_obstacles: int = 3
    obstacle_max_radius: float = 0.3
    mouse_mass: float = 0.5
    mouse_response_time: float = 0.1
    mouse_max_force: float = 2.5
    mouse_max_speed: float = 1.5
    margin: float = 0.01
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)   # MuJoCo's default
    iterations: int = 1
    ls_iterations: int = 4
    solver: str = "Newton"
    refsafe: bool = True


def body_z(p: SceneParams) -> float:
    """Height of every body centre, m: the larger radius, so no sphere dips below the floor."""
    return max(p.cat_radius, p.mouse_radius)


def obstacle_dz(rho, big_r: float):
    """Height of an obstacle centre above the plane of body centres, m, for footprint ``rho``.

    ``rho`` (m, any array shape, ``0 < rho <= big_r``) is the radius of the disc the sphere of
    radius ``big_r`` cuts from that plane. Works on NumPy and JAX arrays.
    """
    return (big_r * big_r - rho * rho) ** 0.5


def build_contact_spec(p: SceneParams, c: ContactParams) -> mujoco.MjSpec:
    """The composed v1 ``mujoco.MjSpec`` (see the module docstring)."""
    spec = build_spec(p)
    opt = spec.option
    opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    opt.iterations, opt.ls_iterations = c.iterations, c.ls_iterations
    opt.solver = {"Newton": mujoco.mjtSolver.mjSOL_NEWTON, "CG": mujoco.mjtSolver.mjSOL_CG}[c.solver]
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL      # MJX rejects elliptic cones with condim 1
    if not c.refsafe:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
    z = body_z(p)
    big = 2.0 * p.arena_size                          # plane geoms are infinite; size is visual
    h = np.sqrt(0.5)
    # A plane's normal is its local z axis; these unit quaternions turn it to point inward.
    for name, pos, quat in (("plane_xlo", [0, 0, z], [h, 0, h, 0]),
                            ("plane_xhi", [p.arena_size, 0, z], [h, 0, -h, 0]),
                            ("plane_ylo", [0, 0, z], [h, -h, 0, 0]),
                            ("plane_yhi", [0, p.arena_size, z], [h, h, 0, 0])):
        g = spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, pos=pos,
                                    quat=quat, size=[big, big, 0.1], rgba=[0, 0, 0, 0])
        g.contype, g.conaffinity, g.condim = 0, 1, 1
        # Mixed with the body's (solmix 0.5 each): set both so a contact uses exactly these.
        g.solref, g.solimp = list(c.solref), list(c.solimp)
    for body in spec.bodies:
        if body.name.startswith(("cat", "mouse")) and body.geoms:
            body.pos = [0.0, 0.0, z]
            geom = body.geoms[0]
            geom.contype, geom.conaffinity, geom.condim = 1, 1, 1
            geom.margin, geom.solref, geom.solimp = c.margin, list(c.solref), list(c.solimp)
            if body.name.startswith("mouse"):
                geom.mass = c.mouse_mass
    kv = c.mouse_mass / c.mouse_response_time
    for k in range(p.n_mice):
        for ax in "xy":
            a = spec.add_actuator(name=f"mouse{k}/v{ax}", target=f"mouse{k}/{ax}",
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_velocity(kv=kv)
            a.ctrlrange = [-c.mouse_max_speed, c.mouse_max_speed]
            a.forcerange = [-c.mouse_max_force, c.mouse_max_force]
            a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for k in range(c.n_obstacles):
        # Parked outside the arena until reset places it (mocap_pos is per-episode data).
        b = spec.worldbody.add_body(name=f"obstacle{k}", mocap=True, pos=[-10.0 - k, -10.0, z])
        g = b.add_geom(name=f"obstacle{k}/geom", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                       size=[c.obstacle_max_radius, 0, 0], rgba=[0.3, 0.6, 0.3, 1])
        g.contype, g.conaffinity, g.condim = 0, 1, 1
        g.solref, g.solimp = list(c.solref), list(c.solimp)
    return spec


def build_contact_model(p: SceneParams, c: ContactParams) -> mujoco.MjModel:
    """Compile the v1 scene; checks the documented joint/actuator/mocap order."""
    m = build_contact_spec(p, c).compile()
    nb = p.n_cats + p.n_mice
    if m.nq != 2 * nb or m.nv != 2 * nb or m.nu != 2 * nb or m.nmocap != c.n_obstacles:
        raise RuntimeError("v1 scene has unexpected sizes (nq, nv, nu, nmocap)")
    for k in range(p.n_mice):   # mice servos follow the cats' motors: ctrl = [cats..., mice...]
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"mouse{k}/vx")
        if a != 2 * (p.n_cats + k) or m.actuator_trnid[a, 0] != m.jnt_qposadr[
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"mouse{k}/x")]:
            raise RuntimeError("v1 scene has an unexpected actuator order")
    return m
