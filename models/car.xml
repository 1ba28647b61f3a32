<!--
  Car parking by tyre friction: a small (1:10 scale) rear-wheel-drive car with a steered front
  axle must drive from the start into a perpendicular parking bay between two parked cars.

  How MuJoCo provides the dynamics (no kinematic shortcut: the car moves only because its
  wheels roll on the ground with friction):
  * chassis body "chassis" (1.5 kg box 0.40 x 0.20 x 0.06 m) on slide "x", slide "y" (world
    x, y), slide "z" (world z, so the weight rests on the tyres) and hinge "yaw" (world z, in
    that order). Roll and pitch are not modelled.
  * Four wheels: spheres of radius 0.05 m, 0.1 kg, each on its own hinge about the wheel axle.
    The rear wheels ("rear_left", "rear_right") hang on the chassis; the front wheels
    ("front_left", "front_right", passive) hang on the front axle body "axle", which turns on
    hinge "steer" (about z, range +-0.5 rad): fifth-wheel steering, minimum turning radius
    about 0.5 m.
  * Traction: motor "drive" acts on the fixed tendon "rear_axle" = rear_left + rear_right, so
    ctrl is the torque on each rear wheel (ctrlrange [-0.12, 0.12] N m, about 2.4 N of
    tractive force per wheel, below the friction limit). Steering: position servo "steering"
    on "steer" (kp 4, joint damping 0.1), ctrl = steering angle target in [-0.5, 0.5] rad.
  * Wheel-ground contacts (sphere-plane, friction 1.0 sliding, 0.005 torsional, 0.0001
    rolling) transmit the wheel torques to the chassis and resist sideways slip: that is
    what makes the car drive and turn. Wheel hinges have a little damping (rolling
    resistance), so an unpowered car coasts to rest.
  * Collision filtering: ground (contype 1, conaffinity 0) touches the wheels (contype 2,
    conaffinity 1) only; the chassis (contype 2, conaffinity 0) touches nothing but
    obstacles; obstacles (group 3, contype 0, conaffinity 2) touch wheels and chassis, never
    the ground. The ground is not an obstacle.
  * Obstacles: parked cars "parked_left", "parked_right" (1.0 m apart: a 0.8 m wide bay for a 0.34 m wide car) and
    the curb "curb" behind the bay.
  * implicitfast at 0.01 s (half the default contact time constant 0.02 s).
-->
<mujoco model="car">
  <compiler angle="radian"/>
  <option timestep="0.01" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wheel">
      <geom type="sphere" size="0.05" mass="0.1" contype="2" conaffinity="1" friction="1.0 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="obstacle">
      <geom type="box" group="3" contype="0" conaffinity="2" rgba="0.85 0.3 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="1 0 4" dir="0 0 -1"/>
    <geom name="ground" type="plane" pos="1 0.3 0" size="2 1.5 0.01" contype="1" conaffinity="0" friction="1.0 0.005 0.0001" rgba="0.75 0.75 0.75 1"/>
    <geom name="bay_line_left" type="box" pos="1.45 0.85 0.001" size="0.005 0.25 0.001" rgba="1 1 1 1"/>
    <geom name="bay_line_right" type="box" pos="2.15 0.85 0.001" size="0.005 0.25 0.001" rgba="1 1 1 1"/>
    <geom name="parked_left" class="obstacle" pos="1.3 0.85 0.08" size="0.1 0.21 0.07"/>
    <geom name="parked_right" class="obstacle" pos="2.3 0.85 0.08" size="0.1 0.21 0.07"/>
    <geom name="curb" class="obstacle" pos="1.8 1.2 0.04" size="0.8 0.05 0.04"/>
    <body name="chassis" pos="0 0 0.05">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="chassis" type="box" pos="0 0 0.04" size="0.2 0.1 0.03" mass="1.5" contype="2" conaffinity="0" rgba="0.2 0.4 0.9 1"/>
      <geom name="windscreen" type="box" pos="0.05 0 0.08" size="0.04 0.08 0.015" mass="0" rgba="0.6 0.8 1 1"/>
      <site name="center" pos="0 0 0" size="0.01"/>
      <body name="rear_left_wheel" pos="-0.13 0.12 0">
        <joint name="rear_left" type="hinge" axis="0 1 0" damping="0.002"/>
        <geom name="rear_left" class="wheel"/>
      </body>
      <body name="rear_right_wheel" pos="-0.13 -0.12 0">
        <joint name="rear_right" type="hinge" axis="0 1 0" damping="0.002"/>
        <geom name="rear_right" class="wheel"/>
      </body>
      <body name="axle" pos="0.13 0 0">
        <joint name="steer" type="hinge" axis="0 0 1" range="-0.5 0.5" damping="0.1"/>
        <geom name="axle" type="capsule" fromto="0 -0.1 0 0 0.1 0" size="0.01" mass="0.05" rgba="0.3 0.3 0.3 1"/>
        <body name="front_left_wheel" pos="0 0.12 0">
          <joint name="front_left" type="hinge" axis="0 1 0" damping="0.002"/>
          <geom name="front_left" class="wheel"/>
        </body>
        <body name="front_right_wheel" pos="0 -0.12 0">
          <joint name="front_right" type="hinge" axis="0 1 0" damping="0.002"/>
          <geom name="front_right" class="wheel"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="rear_axle">
      <joint joint="rear_left" coef="1"/>
      <joint joint="rear_right" coef="1"/>
    </fixed>
  </tendon>
  <actuator>
    <motor name="drive" tendon="rear_axle" gear="1" ctrlrange="-0.12 0.12"/>
    <position name="steering" joint="steer" kp="4" ctrlrange="-0.5 0.5"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.6 0 0 0 0 0 0 0 0" qvel="0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
