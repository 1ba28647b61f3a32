<!--
  Bugtrap (the paper's prose: "escape a local minimum"): kinematic point robot in [0,1]^2,
  cost = path length.

  Geometry: a square U-shaped enclosure, outer (0.3,0.3)-(0.7,0.7), walls 0.04 thick, whose
  closed back faces the goal (+x) and whose open side faces away from it (-x), narrowed by two
  lips to a slot 0.08 wide:
      back wall    (0.66,0.30)-(0.70,0.70)
      top wall     (0.30,0.66)-(0.66,0.70)
      bottom wall  (0.30,0.30)-(0.66,0.34)
      upper lip    (0.30,0.54)-(0.34,0.66)
      lower lip    (0.30,0.34)-(0.34,0.46)      => opening x in [0.30,0.34], y in (0.46,0.54)
  Interior (0.34,0.34)-(0.66,0.66). Start (0.55, 0.5) inside, near the back wall, so that
  moving towards the goal leads into the local minimum; goal ball r = 0.1 around (0.9, 0.5),
  outside behind the back wall. The shortest path leaves through the slot (to the left), turns
  around a corner (0.3,0.3) or (0.3,0.7) and the back corner: about 0.95 long (to the goal ball), against 0.25 straight.

  How MuJoCo realises the paper's first-order dynamics q' = u, ||u|| <= 1:
  * gravity is 0; the robot is a tiny sphere (radius 1e-3) on body "robot" with slide joints
    "x" and "y" (world x and y; robot at z = 0).
  * Each slide has mass m = 1 and joint damping b = 2e8. The Euler integrator treats damping
    implicitly: (m + h b) v' = m v + h f. The motors "vx", "vy" have gear = b, so f = b u and
    v' = (m v + h b u) / (m + h b): with h b / m = 1e6 the joint velocity equals the commanded
    ctrl u to a relative 1e-6 after the first step, i.e. ctrl is the paper's velocity.
  * Timestep h = 0.005 s (as kink): path lengths at unit speed move in steps of 0.005.
  * ctrlrange [-1, 1] per axis; the sidecar restricts samples to the unit disk (max_norm = 1).
    At most 0.005 per step (0.15 per extension), far less than the wall thickness.
  * Walls are box geoms in group 3 (contype 0, conaffinity 1: they collide with the robot,
    never with each other).
-->
<mujoco model="bugtrap">
  <option timestep="0.005" gravity="0 0 0" integrator="Euler"/>
  <default>
    <default class="obstacle">
      <geom type="box" group="3" contype="0" conaffinity="1" rgba="0.45 0.45 0.5 1"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" pos="0.5 0.5 -0.06" size="0.5 0.5 0.01" contype="0" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <geom name="back" class="obstacle" pos="0.68 0.5 0" size="0.02 0.2 0.05"/>
    <geom name="top" class="obstacle" pos="0.48 0.68 0" size="0.18 0.02 0.05"/>
    <geom name="bottom" class="obstacle" pos="0.48 0.32 0" size="0.18 0.02 0.05"/>
    <geom name="lip_upper" class="obstacle" pos="0.32 0.6 0" size="0.02 0.06 0.05"/>
    <geom name="lip_lower" class="obstacle" pos="0.32 0.4 0" size="0.02 0.06 0.05"/>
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
    <key name="start" qpos="0.55 0.5" qvel="0 0"/>
  </keyframe>
</mujoco>
