<!--
  A ball chases a cup (tests of goals on the model's entities). The ball slides in x and y
  under damping 5 N s/m and motors of gear 5 (ctrl in [-1, 1]: a terminal speed of |ctrl| m/s,
  reached in about 0.2 s). The cup slides along x with no damping or actuator: the keyframe
  "start" sets it moving at 0.2 m/s, so it drifts from x = 0.5 to x = 0.9 in 2 s. Site "tip"
  sits on the ball's rim; body "pointer" turns about z on its own hinge "yaw" (a yaw goal).
  No geom collides (contype = conaffinity = 0).
-->
<mujoco model="chase">
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 0"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="ball" pos="0 0 0.05">
      <joint name="x" type="slide" axis="1 0 0" damping="5"/>
      <joint name="y" type="slide" axis="0 1 0" damping="5"/>
      <geom name="ball" type="sphere" size="0.05" mass="1"/>
      <site name="tip" pos="0.05 0 0" size="0.01"/>
      <body name="pointer">
        <joint name="yaw" type="hinge" axis="0 0 1" damping="0.05"/>
        <geom name="pointer" type="capsule" fromto="0 0 0.06 0.1 0 0.06" size="0.01" mass="0.1"/>
      </body>
    </body>
    <body name="cup" pos="0.5 0.5 0.05">
      <joint name="cup_x" type="slide" axis="1 0 0"/>
      <geom name="cup" type="cylinder" size="0.08 0.02" mass="1"/>
    </body>
    <body name="goal_marker" pos="0.5 0.2 0.05" quat="0.7071068 0 0 0.7071068">
      <geom name="goal_marker" type="box" size="0.03 0.01 0.01"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="fx" joint="x" gear="5" ctrlrange="-1 1"/>
    <motor name="fy" joint="y" gear="5" ctrlrange="-1 1"/>
    <motor name="turn" joint="yaw" gear="0.1" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0 0 0 0" qvel="0 0 0 0.2"/>
    <key name="parked" qpos="0.2 0.1 0 0.5" qvel="0 0 0 0"/>
  </keyframe>
</mujoco>
