<!--
  A planar two-link arm that starts at a joint limit (tests of soft limits). The shoulder's
  range is [0, 2.5] rad and the keyframe "start" puts it at 0, the lower limit; the elbow's
  range is [-2.5, 2.5]. Hinges about z, no gravity in the plane, damping 0.5 N m s; motors of
  gear 1 with ctrlrange +-2 (shoulder) and +-1 N m (elbow). The fingertip site "tip" is 0.7 m
  from the shoulder when the arm is straight. No geom collides.
-->
<mujoco model="limit_arm">
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.5"/>
    <geom type="capsule" size="0.02" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="link1">
      <joint name="shoulder" range="0 2.5"/>
      <geom name="link1" fromto="0 0 0 0.4 0 0" mass="1"/>
      <body name="link2" pos="0.4 0 0">
        <joint name="elbow" range="-2.5 2.5"/>
        <geom name="link2" fromto="0 0 0 0.3 0 0" mass="0.5"/>
        <site name="tip" pos="0.3 0 0" size="0.01"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="t1" joint="shoulder" ctrlrange="-2 2"/>
    <motor name="t2" joint="elbow" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0 0"/>
  </keyframe>
</mujoco>
