<!--
  Cart-pole swing-up: a cart on a horizontal track pushed by a force-limited motor, carrying a
  pole on a passive hinge. The pole starts hanging down at rest and must be swung up into a
  balance region around the upright position, with the cart staying on the track.

  How MuJoCo provides the dynamics (no hand-written equations):
  * slide "cart" along world x on body "cart" (mass 1 kg); hinge "pole" about world y at the
    cart's origin. The pole is a uniform rod of mass 0.1 kg and length 1 m (inertial at its
    midpoint, 0.5 m below the hinge at pole = 0, rotational inertia m L^2 / 12 about y).
  * pole = 0 hangs straight down (the stable equilibrium), pole = pi is upright. Gravity
    (0, 0, -9.81) and the cart-pole coupling (the full manipulator equation with Coriolis
    terms) come from MuJoCo's rigid-body dynamics.
  * motor "push" on "cart" with gear 1: ctrl is the horizontal force in N, ctrlrange [-10, 10].
  * A little joint damping (0.01) keeps it honest; no friction, no contacts (all geoms are
    visual: contype = conaffinity = 0). The track ends at x = +-1.5 m are state bounds in the
    sidecar (leaving them is infeasible), drawn here as end stops.
  * RK4 at 0.02 s: no contacts, smooth dynamics, accurate at this step.
-->
<mujoco model="cartpole">
  <option timestep="0.02" gravity="0 0 -9.81" integrator="RK4"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" pos="0 0 -1.3" size="3 1 0.01" rgba="0.9 0.9 0.9 1"/>
    <geom name="rail" type="capsule" fromto="-1.6 0 0 1.6 0 0" size="0.01" rgba="0.5 0.5 0.5 1"/>
    <geom name="stop_left" type="box" pos="-1.65 0 0" size="0.02 0.06 0.06" rgba="0.3 0.3 0.3 1"/>
    <geom name="stop_right" type="box" pos="1.65 0 0" size="0.02 0.06 0.06" rgba="0.3 0.3 0.3 1"/>
    <body name="cart">
      <joint name="cart" type="slide" axis="1 0 0" damping="0.01"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="cart" type="box" size="0.15 0.08 0.05" mass="0" rgba="0.2 0.4 0.9 1"/>
      <body name="pole">
        <joint name="pole" type="hinge" axis="0 1 0" damping="0.01"/>
        <inertial pos="0 0 -0.5" mass="0.1" diaginertia="0.008333 0.008333 1e-5"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 -1" size="0.02" mass="0" rgba="0.9 0.6 0.1 1"/>
        <site name="tip" pos="0 0 -1" size="0.03"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="cart" gear="1" ctrlrange="-10 10"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0 0" qvel="0 0"/>
  </keyframe>
</mujoco>
