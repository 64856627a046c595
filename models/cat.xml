<!-- One cat: a sphere moving in the plane on two slide joints (x, y), driven by two motors.
     Joint damping acts like drag, so a constant force F gives the terminal speed F / damping;
     scene.py sets damping and gear from the task's cat_max_speed and cat_drag. No joint
     limits (walls are handled in JAX). -->
<mujoco model="catmouse_cat">
  <worldbody>
    <body name="cat" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="5"/>
      <geom name="body" type="sphere" size="0.1" mass="1" rgba="0.2 0.4 0.9 1"
            contype="0" conaffinity="0" condim="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="fx" joint="x" gear="5" ctrlrange="-1 1"/>
    <motor name="fy" joint="y" gear="5" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
