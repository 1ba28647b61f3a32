<!--
  Pendulum swing-up (Hauser & Zhou, AO-x): point mass m = 1 kg on a massless rod L = 1 m,
  g = 9.8; theta = 0 hanging down; omega' = -9.8 sin(theta) + tau, tau in {-2, 0, 2} N m;
  cost = time.

  How MuJoCo realises it: hinge "hinge" about world y at the origin; the pendulum body's
  <inertial> puts mass 1 at (0, 0, -1) with rotational inertia 1e-12 (MuJoCo requires it
  positive), so the inertia about the hinge is m L^2 + 1e-12 = 1 to a relative 1e-12 (far
  below the RK4 error) and gravity (0, 0, -9.8) gives the torque -9.8 sin(theta). The rod and
  bob geoms are visual only (mass 0, no contacts). No damping, friction or armature. Motor
  "torque" with gear 1, ctrlrange [-2, 2] (the sidecar restricts it to {-2, 0, 2}).
  MuJoCo's default semi-implicit Euler at the paper's integration step 0.01 s:
  omega += dt * (-9.8 sin(theta) + tau); theta += dt * omega. It is 3.5x cheaper per step than
  RK4 here (1.7 vs 6 us), the planner's bottleneck; tests/test_models.py checks it against the
  same scheme exactly and against an accurate ODE solution within the scheme's O(dt) error.
-->
<mujoco model="pendulum">
  <option timestep="0.01" gravity="0 0 -9.8" integrator="Euler"/>
  <worldbody>
    <body name="pendulum">
      <inertial pos="0 0 -1" mass="1" diaginertia="1e-12 1e-12 1e-12"/>
      <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -1" size="0.02" mass="0" contype="0" conaffinity="0" rgba="0.6 0.6 0.6 1"/>
      <geom name="bob" type="sphere" pos="0 0 -1" size="0.06" mass="0" contype="0" conaffinity="0" rgba="0.9 0.2 0.1 1"/>
      <site name="tip" pos="0 0 -1" size="0.01"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="1" ctrlrange="-2 2"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0" qvel="0"/>
  </keyframe>
</mujoco>
