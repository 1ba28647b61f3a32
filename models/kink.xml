<!--
  Kink (Hauser & Zhou, AO-x): kinematic point robot in [0,1]^2, cost = path length.

  How MuJoCo realises the paper's first-order dynamics q' = u, ||u|| <= 1:
  * gravity is 0; the robot is a tiny sphere (radius 1e-3) on body "robot" with slide joints
    "x" and "y" (world x and y; robot at z = 0).
  * Each slide has mass m = 1 and joint damping b = 2e8. The Euler integrator treats damping
    implicitly: (m + h b) v' = m v + h f. The motors "vx", "vy" have gear = b, so f = b u and
    v' = (m v + h b u) / (m + h b): with h b / m = 1e6 the joint velocity equals the commanded
    ctrl u to a relative 1e-6 after the first step (and to 1e-12 after the second), i.e. ctrl
    is the paper's velocity in units/s and qpos is the paper's state.
  * Timestep h = 0.005 s: at unit speed a path's length moves in steps of 0.005, so costs are
    quantised 4x finer than the optimum's 2 % margin (at 0.01 the 30-s AO-RRT median on kink
    was 0.87, 2.0 % above the optimum 0.8529; at 0.005 it is 0.865, 1.4 %).
  * ctrlrange [-1, 1] per axis; the sidecar restricts samples to the unit disk (max_norm = 1).
    Extensions last at most 0.15 s, so each one is at most 0.15 long.
  * Obstacles (reference implementation, corridor width w = 0.02) are box geoms in group 3
    (contype 0, conaffinity 1: they collide with the robot, never with each other):
      (0.3,0)-(0.51,0.19)  (0.51,0)-(0.7,0.29)  (0.3,0.21)-(0.49,0.7)  (0.49,0.31)-(0.7,0.7)
  * Start (0.06, 0.25); goal ball r = 0.1 around (0.94, 0.25) (in kink.toml).
-->
<mujoco model="kink">
  <option timestep="0.005" gravity="0 0 0" integrator="Euler"/>
  <default>
    <default class="obstacle">
      <geom type="box" group="3" contype="0" conaffinity="1" rgba="0.45 0.45 0.5 1"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="0.5 0.5 -0.06" size="0.5 0.5 0.01" contype="0" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <geom name="obs1" class="obstacle" pos="0.405 0.095 0" size="0.105 0.095 0.05"/>
    <geom name="obs2" class="obstacle" pos="0.605 0.145 0" size="0.095 0.145 0.05"/>
    <geom name="obs3" class="obstacle" pos="0.395 0.455 0" size="0.095 0.245 0.05"/>
    <geom name="obs4" class="obstacle" pos="0.595 0.505 0" size="0.105 0.195 0.05"/>
    <body name="robot">
      <inertial pos="0 0 0" mass="1" diaginertia="1e-6 1e-6 1e-6"/>
      <joint name="x" type="slide" axis="1 0 0" damping="2e8"/>
      <joint name="y" type="slide" axis="0 1 0" damping="2e8"/>
      <geom name="robot" type="sphere" size="0.001" contype="1" conaffinity="0" rgba="0.9 0.2 0.1 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="vx" joint="x" gear="2e8" ctrlrange="-1 1"/>
    <motor name="vy" joint="y" gear="2e8" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.06 0.25" qvel="0 0"/>
  </keyframe>
</mujoco>
