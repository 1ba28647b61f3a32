<!--
  Acrobot swing-up: two rigid links in a vertical plane, a passive shoulder and a torque-limited
  elbow (the only actuator). Starting hanging straight down at rest, the acrobot must pump
  energy through the elbow alone and arrive near the fully upright configuration with small
  velocities.

  How MuJoCo provides the dynamics (no hand-written equations):
  * hinge "shoulder" about world y at the origin (passive: no actuator), body "upper"; hinge
    "elbow" about y at the upper link's end, 1 m below the shoulder at rest, body "lower".
  * Each link is a uniform rod, length 1 m, mass 1 kg: inertial at its midpoint with rotational
    inertia m L^2 / 12 = 1/12 about y (Spong's acrobot parameters). Gravity (0, 0, -9.81).
    MuJoCo's rigid-body dynamics give the coupled, underactuated manipulator equation.
  * shoulder = elbow = 0 hangs straight down (stable equilibrium); shoulder = pi, elbow = 0 is
    fully upright (the goal). The elbow angle is relative to the upper link.
  * motor "elbow_torque" on "elbow", gear 1, ctrlrange [-6, 6] N m. Small joint damping 0.02.
  * The geoms are visual only (no contacts: links pass through each other, as in the textbook
    model). RK4 at 0.02 s.
-->
<mujoco model="acrobot">
  <option timestep="0.02" gravity="0 0 -9.81" integrator="RK4"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 1 0" damping="0.02"/>
  </default>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <geom name="floor" type="plane" pos="0 0 -2.2" size="3 1 0.01" rgba="0.9 0.9 0.9 1"/>
    <geom name="mount" type="cylinder" fromto="0 -0.05 0 0 0.05 0" size="0.05" rgba="0.3 0.3 0.3 1"/>
    <body name="upper">
      <joint name="shoulder"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.083333 0.083333 1e-4"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0 0 -1" size="0.04" mass="0" rgba="0.2 0.4 0.9 1"/>
      <body name="lower" pos="0 0 -1">
        <joint name="elbow"/>
        <inertial pos="0 0 -0.5" mass="1" diaginertia="0.083333 0.083333 1e-4"/>
        <geom name="lower" type="capsule" fromto="0 0 0 0 0 -1" size="0.035" mass="0" rgba="0.9 0.6 0.1 1"/>
        <site name="tip" pos="0 0 -1" size="0.04"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow_torque" joint="elbow" gear="1" ctrlrange="-6 6"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0 0" qvel="0 0"/>
  </keyframe>
</mujoco>
