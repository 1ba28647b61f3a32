<!--
  Contacts by pair (tests of [obstacles.pairs] and [obstacles.allow]). A disc "robot" slides in
  x and y (damping 10, motors of gear 10: a terminal speed of |ctrl| m/s) past a wall at
  x = 0.5 that spans y in [0, 0.6], capped by a "bumper" at y in [0.6, 0.7]. A light puck
  (sliding, damped) sits in the robot's way. Every geom collides with every other (contype =
  conaffinity = 1); which contacts are infeasible is the spec's business.
-->
<mujoco model="pairs">
  <option timestep="0.01" gravity="0 0 0"/>
  <worldbody>
    <geom name="wall" type="box" pos="0.5 0.3 0" size="0.05 0.3 0.1"/>
    <geom name="bumper" type="box" pos="0.5 0.65 0" size="0.05 0.05 0.1"/>
    <body name="robot">
      <joint name="rx" type="slide" axis="1 0 0" damping="10"/>
      <joint name="ry" type="slide" axis="0 1 0" damping="10"/>
      <geom name="robot" type="sphere" size="0.05" mass="1"/>
    </body>
    <body name="puck" pos="0.3 0.3 0">
      <joint name="px" type="slide" axis="1 0 0" damping="2"/>
      <joint name="py" type="slide" axis="0 1 0" damping="2"/>
      <geom name="puck" type="sphere" size="0.05" mass="0.2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="fx" joint="rx" gear="10" ctrlrange="-1 1"/>
    <motor name="fy" joint="ry" gear="10" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.1 0.3 0 0"/>
  </keyframe>
</mujoco>
