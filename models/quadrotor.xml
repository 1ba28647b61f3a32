<!--
  Quadrotor through a window: a rigid quadrotor (free joint, 1 kg) starts hovering in one room
  and must fly through a 1 m x 1 m window in a wall into the other room, reaching a goal box.

  How MuJoCo provides the dynamics (no hand-written equations):
  * body "base" on free joint "base" (planning state: position base.x/y/z, orientation
    quaternion base.qw/qx/qy/qz and world-frame linear velocity base.vx/vy/vz; the body-frame
    angular velocity base.wx/wy/wz is in the physics state but not the planning state). Mass 1 kg, diagonal inertia (0.012, 0.012, 0.02) kg m^2.
    Gravity (0, 0, -9.81): hover needs 9.81 N in total, 2.45 N per rotor.
  * Four rotors in "+" layout at sites rotor_front/left/back/right, 0.17 m from the centre.
    Each is a motor with a site transmission whose gear (0 0 1 0 0 +-0.02) produces, in the
    site (= body) frame, a thrust force ctrl along +z and a reaction yaw torque +-0.02 ctrl
    (front/back spin one way, left/right the other). Thrust ctrlrange [0, 5] N per rotor.
    Roll and pitch torques arise from the rotor offsets; all of it is MuJoCo's rigid-body
    dynamics under applied site wrenches.
  * A little linear/angular drag comes from MuJoCo's joint damping on the free joint (0.05).
  * The frame's collision geom "hull" (box 0.22 x 0.22 x 0.05 half-sizes, covering the rotors)
    collides with the wall geoms (group 3, obstacles, red); the arms and rotors are visual.
    The floor is visual: the state bound base.z >= 0.15 keeps the quadrotor off it.
  * Wall at x = 0 (0.1 m thick) across the room, y in [-2.5, 2.5], z in [0, 3], with a window
    y in [-0.5, 0.5], z in [1, 2], built from four boxes around it.
  * Euler (semi-implicit) at 0.01 s: a single free body, smooth dynamics, stable at this step.
-->
<mujoco model="quadrotor">
  <option timestep="0.01" gravity="0 0 -9.81" integrator="Euler"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="obstacle">
      <geom type="box" group="3" contype="0" conaffinity="1" rgba="0.8 0.25 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 0" size="3.2 1.7 0.01" rgba="0.9 0.9 0.9 1"/>
    <geom name="wall_left" class="obstacle" pos="0 -1.05 1.25" size="0.05 0.45 1.25"/>
    <geom name="wall_right" class="obstacle" pos="0 1.05 1.25" size="0.05 0.45 1.25"/>
    <geom name="wall_below" class="obstacle" pos="0 0 0.3" size="0.05 0.6 0.3"/>
    <geom name="wall_above" class="obstacle" pos="0 0 2.05" size="0.05 0.6 0.45"/>
    <geom name="goal_marker" type="box" pos="2 0 1" size="0.5 0.5 0.5" rgba="0.3 0.9 0.3 0.25"/>
    <body name="base" pos="-2 0 1">
      <joint name="base" type="free" damping="0.1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.012 0.012 0.02"/>
      <geom name="hull" type="box" size="0.22 0.22 0.05" contype="1" conaffinity="0" rgba="0.2 0.4 0.9 0.15"/>
      <geom name="core" type="box" size="0.06 0.06 0.03" rgba="0.2 0.4 0.9 1"/>
      <geom name="arm_x" type="capsule" fromto="-0.17 0 0 0.17 0 0" size="0.012" rgba="0.3 0.3 0.3 1"/>
      <geom name="arm_y" type="capsule" fromto="0 -0.17 0 0 0.17 0" size="0.012" rgba="0.3 0.3 0.3 1"/>
      <geom name="prop_front" type="cylinder" pos="0.17 0 0.02" size="0.05 0.004" rgba="0.9 0.2 0.1 0.8"/>
      <geom name="prop_left" type="cylinder" pos="0 0.17 0.02" size="0.05 0.004" rgba="0.1 0.1 0.1 0.8"/>
      <geom name="prop_back" type="cylinder" pos="-0.17 0 0.02" size="0.05 0.004" rgba="0.1 0.1 0.1 0.8"/>
      <geom name="prop_right" type="cylinder" pos="0 -0.17 0.02" size="0.05 0.004" rgba="0.1 0.1 0.1 0.8"/>
      <site name="rotor_front" pos="0.17 0 0" size="0.01"/>
      <site name="rotor_left" pos="0 0.17 0" size="0.01"/>
      <site name="rotor_back" pos="-0.17 0 0" size="0.01"/>
      <site name="rotor_right" pos="0 -0.17 0" size="0.01"/>
      <site name="center" pos="0 0 0" size="0.01"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="thrust_front" site="rotor_front" gear="0 0 1 0 0 -0.02" ctrlrange="0 5"/>
    <motor name="thrust_left" site="rotor_left" gear="0 0 1 0 0 0.02" ctrlrange="0 5"/>
    <motor name="thrust_back" site="rotor_back" gear="0 0 1 0 0 -0.02" ctrlrange="0 5"/>
    <motor name="thrust_right" site="rotor_right" gear="0 0 1 0 0 0.02" ctrlrange="0 5"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="-2 0 1 1 0 0 0" qvel="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
