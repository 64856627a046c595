<!-- Arena of catmouse-continuous: a square floor with four walls, planar fast physics.
     scene.py resizes the floor and walls to the configured arena side and attaches cats and
     mice. Walls and floor are visual only (contype=conaffinity=0): bodies are kept inside
     by clamping positions and velocities in JAX, so the walls add no solver constraints. -->
<mujoco model="catmouse_arena">
  <compiler angle="radian" autolimits="true"/>
  <!-- Fast settings: no gravity (planar), explicit Euler without implicit damping, one
       Newton iteration, sparse Jacobian, contacts off, and the constraint stage disabled:
       the scene has no constraint rows, so skipping the stage changes no result (tested
       bit for bit) and made MJX physics 10% faster at 3 + 2 on an H100. -->
  <option timestep="0.1" gravity="0 0 0" integrator="Euler" solver="Newton" iterations="1"
          ls_iterations="4" jacobian="sparse">
    <flag contact="disable" eulerdamp="disable" constraint="disable"/>
  </option>
  <visual>
    <global offwidth="640" offheight="640"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="4 4"/>
    <material name="wall" rgba="0.35 0.35 0.4 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 10" dir="0 0 -1" directional="true"/>
    <!-- Arena spans [0, L] x [0, L]; scene.py sets L (default sizes below are for L = 4). -->
    <geom name="floor" type="plane" pos="2 2 0" size="2 2 0.1" material="floor"
          contype="0" conaffinity="0"/>
    <geom name="wall_xlo" type="box" pos="-0.05 2 0.1" size="0.05 2.1 0.1" material="wall"
          contype="0" conaffinity="0"/>
    <geom name="wall_xhi" type="box" pos="4.05 2 0.1" size="0.05 2.1 0.1" material="wall"
          contype="0" conaffinity="0"/>
    <geom name="wall_ylo" type="box" pos="2 -0.05 0.1" size="2.1 0.05 0.1" material="wall"
          contype="0" conaffinity="0"/>
    <geom name="wall_yhi" type="box" pos="2 4.05 0.1" size="2.1 0.05 0.1" material="wall"
          contype="0" conaffinity="0"/>
    <camera name="top" pos="2 2 6" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
