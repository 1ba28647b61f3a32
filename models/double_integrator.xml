<!--
  Double integrator (Hauser & Zhou, AO-x): state (q, v) in [0,1]^2 x [-1,1]^2, q' = v, v' = u,
  u in [-5,5]^2; cost = time.

  How MuJoCo realises it: gravity 0; body "point" (mass 1) with slide joints "x", "y" (world x
  and y), no damping, no friction, no contacts; motors "ax", "ay" with gear 1 and ctrlrange
  [-5, 5], so qacc = ctrl exactly (ctrl is the acceleration). RK4 at timestep 0.05 (the
  paper's integration step) is exact for constant acceleration (to round-off).
-->
<mujoco model="double_integrator">
  <option timestep="0.05" gravity="0 0 0" integrator="RK4"/>
  <worldbody>
    <geom name="floor" type="plane" pos="0.5 0.5 -0.02" size="0.5 0.5 0.01" contype="0" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <body name="point">
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom name="point" type="sphere" size="0.01" contype="0" conaffinity="0" rgba="0.9 0.2 0.1 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="ax" joint="x" gear="1" ctrlrange="-5 5"/>
    <motor name="ay" joint="y" gear="1" ctrlrange="-5 5"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.06 0.25" qvel="0 0"/>
  </keyframe>
</mujoco>
