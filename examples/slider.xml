<!--
  A 1 kg block on a frictionless rail, pushed by a force in [-1, 1] N: q'' = u (RK4 is exact
  for a constant force). Reach x = 1 and stop there, in minimum time. The post beside the rail
  is an obstacle (group 3) that the block never touches; it shows how obstacles are declared.
-->
<mujoco model="slider">
  <option timestep="0.02" gravity="0 0 0" integrator="RK4"/>
  <worldbody>
    <geom name="post" type="box" pos="0.5 0.3 0" size="0.05 0.05 0.05" group="3" rgba="0.9 0.3 0.1 1"/>
    <body name="block">
      <joint name="q" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" rgba="0.2 0.5 0.9 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="force" joint="q" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0" qvel="0"/>
  </keyframe>
</mujoco>
