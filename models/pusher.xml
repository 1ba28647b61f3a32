<!--
  Planar pushing: a round pusher moving in the table plane must push a square box (which it
  cannot grasp or pull) to a goal position and orientation, inside a walled arena.

  How MuJoCo provides the dynamics (no hand-written contact model):
  * Pusher: body "pusher" (1 kg) on slide "pusher_x", slide "pusher_y" (world x, y), a
    vertical cylinder geom (radius 0.04 m) hovering 5 mm above the table, so it touches the box
    but not the table. Velocity servos "vx", "vy" (kv 40 N s/m, forcerange +-20 N): ctrl is the
    commanded pusher velocity in [-0.3, 0.3] m/s, tracked within a few hundredths of a second.
  * Box: body "box" (0.5 kg, 0.2 x 0.2 x 0.1 m) on slide "box_x", slide "box_y", slide
    "box_z" (world z: its weight rests on the table, so table friction is real contact
    friction) and hinge "box_yaw" (about z), in that order. Box-table contacts (box-plane, up
    to four corner contacts, friction 0.4) give the frictional force and torque that stop the
    box and make its rotation depend on where it is pushed; pusher-box contacts (friction 0.4)
    push it. Both are ordinary dynamics.
  * Collision filtering: table (contype 1, conaffinity 0) touches the box (contype 2,
    conaffinity 5) only; the pusher (contype 4, conaffinity 0) touches the box and the walls;
    walls (group 3, obstacles, contype 0, conaffinity 6) touch pusher and box, never the
    table. Any wall contact is infeasible.
  * Arena walls enclose x in [-0.5, 0.5], y in [-0.4, 0.4].
  * implicitfast at 0.02 s (the velocity servos' damping is integrated implicitly). Was 0.01 s;
    0.02 s halves the physics per extension, which AO-EST needed (issue 6: 2/4 -> 4/4 solved in
    20 s). MuJoCo's refsafe raises the contact time constant to 2 timesteps (0.04 s): the
    resting box sinks at most 4 mm into the table (2 mm at 0.01 s) and a 1.5 s off-centre push
    gives the same box position within 3 mm and a 0.41 rad turn instead of 0.52.
-->
<mujoco model="pusher">
  <compiler angle="radian"/>
  <option timestep="0.02" gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wall">
      <geom type="box" group="3" contype="0" conaffinity="6" rgba="0.8 0.25 0.2 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="table" type="plane" size="0.7 0.55 0.01" contype="1" conaffinity="0" friction="0.4 0.005 0.0001" rgba="0.8 0.75 0.65 1"/>
    <geom name="wall_east" class="wall" pos="0.525 0 0.05" size="0.025 0.425 0.05"/>
    <geom name="wall_west" class="wall" pos="-0.525 0 0.05" size="0.025 0.425 0.05"/>
    <geom name="wall_north" class="wall" pos="0 0.425 0.05" size="0.55 0.025 0.05"/>
    <geom name="wall_south" class="wall" pos="0 -0.425 0.05" size="0.55 0.025 0.05"/>
    <geom name="goal_marker" type="box" pos="0.2 0.15 0.0005" euler="0 0 0.7853981633974483" size="0.1 0.1 0.0005" rgba="0.3 0.9 0.3 0.5"/>
    <body name="pusher" pos="0 0 0.045">
      <joint name="pusher_x" type="slide" axis="1 0 0"/>
      <joint name="pusher_y" type="slide" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
      <geom name="pusher" type="cylinder" size="0.04 0.04" contype="4" conaffinity="0" friction="0.4 0.005 0.0001" rgba="0.2 0.4 0.9 1"/>
    </body>
    <body name="box" pos="0 0 0.05">
      <joint name="box_x" type="slide" axis="1 0 0"/>
      <joint name="box_y" type="slide" axis="0 1 0"/>
      <joint name="box_z" type="slide" axis="0 0 1"/>
      <joint name="box_yaw" type="hinge" axis="0 0 1"/>
      <geom name="box" type="box" size="0.1 0.1 0.05" mass="0.5" contype="2" conaffinity="5" friction="0.4 0.005 0.0001" rgba="0.9 0.6 0.1 1"/>
      <geom name="box_mark" type="box" pos="0.09 0 0.051" size="0.01 0.03 0.001" rgba="0.2 0.2 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="pusher_x" kv="40" ctrlrange="-0.3 0.3" forcerange="-20 20"/>
    <velocity name="vy" joint="pusher_y" kv="40" ctrlrange="-0.3 0.3" forcerange="-20 20"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="-0.3 0 0 0 0 0" qvel="0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
