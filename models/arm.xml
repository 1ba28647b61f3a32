<!--
  Planar 3-link arm reaching around an obstacle: a torque-limited arm in the horizontal plane
  starts stretched out along +x and must bring its end-effector site "ee" to a target behind a
  pillar, without any link touching the pillar, using little control effort.

  How MuJoCo provides the dynamics (no hand-written equations):
  * Three hinges about world z: "shoulder" at the origin (range [-1, 3] rad, so the arm cannot
    swing round the other way), "elbow" and "wrist" (ranges +-2.6 rad); the limits are
    MuJoCo joint-limit constraints. Links are capsules of length
    0.5, 0.4, 0.3 m and mass 1.0, 0.7, 0.4 kg (MuJoCo computes inertias from the geoms);
    joint damping 1 N m s (joint speeds settle near torque / damping). Gravity (0, 0, -9.81) is along the hinge axes, so it does no
    work: the arm moves in a horizontal plane and only its own inertia (with all the Coriolis
    coupling of a 3-link chain) resists the motors.
  * Motors "tau_shoulder", "tau_elbow", "tau_wrist" with gear 1; ctrlrange +-4, +-2.5, +-1 N m.
  * Obstacle: the pillar "pillar" (cylinder radius 0.15 m at (0.7, 0.7), group 3, contype 0,
    conaffinity 1) touches the links (contype 1, conaffinity 0); the links never touch each
    other. The straight sweep of the extended arm (radius 1.2 m) hits it, so the arm must
    fold to pass under it.
  * Target: the end-effector site "ee" within 0.08 m of (-0.3, 0.9, 0) (in the sidecar).
  * implicitfast at 0.01 s.
-->
<mujoco model="arm">
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 0 1" damping="1.0"/>
    <default class="link">
      <geom type="capsule" size="0.03" contype="1" conaffinity="0" density="0"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.1" size="1.5 1.5 0.01" rgba="0.9 0.9 0.9 1"/>
    <geom name="base" type="cylinder" size="0.06 0.05" pos="0 0 -0.05" rgba="0.3 0.3 0.3 1"/>
    <geom name="pillar" type="cylinder" pos="0.7 0.7 0" size="0.15 0.1" group="3" contype="0" conaffinity="1" rgba="0.85 0.25 0.2 1"/>
    <geom name="target_marker" type="sphere" pos="-0.3 0.9 0" size="0.08" rgba="0.3 0.9 0.3 0.4"/>
    <body name="link1">
      <joint name="shoulder" range="-1.0 3.0"/>
      <geom name="link1" class="link" fromto="0 0 0 0.5 0 0" mass="1.0" rgba="0.2 0.4 0.9 1"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="elbow" range="-2.6 2.6"/>
        <geom name="link2" class="link" fromto="0 0 0 0.4 0 0" mass="0.7" rgba="0.3 0.5 0.95 1"/>
        <body name="link3" pos="0.4 0 0">
          <joint name="wrist" range="-2.6 2.6"/>
          <geom name="link3" class="link" fromto="0 0 0 0.3 0 0" mass="0.4" rgba="0.4 0.6 1 1"/>
          <site name="ee" pos="0.3 0 0" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_shoulder" joint="shoulder" gear="1" ctrlrange="-4 4"/>
    <motor name="tau_elbow" joint="elbow" gear="1" ctrlrange="-2.5 2.5"/>
    <motor name="tau_wrist" joint="wrist" gear="1" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0 0 0" qvel="0 0 0"/>
  </keyframe>
</mujoco>
