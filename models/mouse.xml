<!-- One mouse: a sphere on two slide joints (x, y) without actuators or damping. The task
     moves mice kinematically: it writes their joint velocities before each physics step, so
     Euler integration moves them by velocity * timestep exactly. -->
<mujoco model="catmouse_mouse">
  <worldbody>
    <body name="mouse" pos="0 0 0.075">
      <joint name="x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="y" type="slide" axis="0 1 0" damping="0"/>
      <geom name="body" type="sphere" size="0.075" mass="0.5" rgba="0.9 0.3 0.2 1"
            contype="0" conaffinity="0" condim="1"/>
    </body>
  </worldbody>
</mujoco>
