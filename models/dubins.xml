<!--
  Dubins car (Hauser & Zhou, AO-x): state (x, y, theta), control (v, phi), v in {-1, +1},
  phi = turn rate in [-pi, pi]; x' = v cos(theta), y' = v sin(theta), theta' = phi.
  Cost = execution time = distance travelled (|v| = 1).

  How MuJoCo realises it (first order through overwhelming damping, as in the kinematic models):
  * gravity 0; body "car" with slide "x" (world x), slide "y" (world y) and hinge "theta"
    (axis z) in that order, so the car's frame is rotated by theta. Mass 1 and rotational
    inertia 1 about z, all at the body origin (diagonal mass matrix).
  * Joint damping b = 1e8 on all three joints. The Euler integrator treats damping implicitly,
    (M + h B) v' = M v + h f, so with h b / m = 1e6 each joint velocity reaches f / b within
    one step (relative error 1e-6).
  * "drive": motor with site transmission at site "car" (body origin), gear "1e8 0 0 0 0 0":
    a force b v along the car's heading (its local x axis), so (x', y') = v (cos theta, sin
    theta): ctrl = v, ctrlrange [-1, 1], sidecar restricts it to {-1, +1}.
  * "turn": motor on "theta" with gear b: theta' = ctrl = phi in [-pi, pi], regardless of v
    (the reference implementation's turn rate; a constant control traces an arc of radius
    1 / |phi|, a straight line for phi = 0).
  * Discretisation: each Euler step moves the car a chord of length h along the heading at the
    start of the step, so a constant control traces a polygon inscribed in a circle of radius
    (h/2) / sin(h |phi| / 2) (relative radius error (h phi)^2 / 24 <= 4.2e-5 at h = 0.01), whose
    heading lags the exact one by half a step: positions deviate from the exact arc by at most
    about (h/2) * |phi| * t (<= 4e-3 after a full 0.25 s extension at |phi| = pi). That is the
    model's own (consistent) dynamics; timestep 0.01 is kept for speed (25 steps/extension).
  * No obstacles; the car's geoms collide with nothing.
-->
<mujoco model="dubins">
  <option timestep="0.01" gravity="0 0 0" integrator="Euler"/>
  <worldbody>
    <geom name="floor" type="plane" pos="0.5 0.5 -0.02" size="0.5 0.5 0.01" contype="0" conaffinity="0" rgba="0.9 0.9 0.9 1"/>
    <body name="car">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <joint name="x" type="slide" axis="1 0 0" damping="1e8"/>
      <joint name="y" type="slide" axis="0 1 0" damping="1e8"/>
      <joint name="theta" type="hinge" axis="0 0 1" damping="1e8"/>
      <geom name="chassis" type="box" size="0.02 0.01 0.005" contype="0" conaffinity="0" rgba="0.2 0.4 0.9 1"/>
      <geom name="nose" type="sphere" pos="0.02 0 0" size="0.006" contype="0" conaffinity="0" rgba="0.9 0.2 0.1 1"/>
      <site name="car" pos="0 0 0" size="0.002"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="drive" site="car" gear="1e8 0 0 0 0 0" ctrlrange="-1 1"/>
    <motor name="turn" joint="theta" gear="1e8" ctrlrange="-3.141592653589793 3.141592653589793"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.5 0.3 0" qvel="0 0 0"/>
  </keyframe>
</mujoco>
