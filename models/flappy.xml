<!--
  Flappy (Hauser & Zhou, AO-x): screen [0,1000] x [0,600] px, state (x, y, v_y),
  x' = 5, y' = v_y, v_y' = -1 + 4 u with binary u in {0, 1}.

  How MuJoCo realises it (units: px, s):
  * The screen is the world x-z plane: slide "x" along world x, slide "y" along world z (up),
    on body "bird" with mass 1; gravity (0, 0, -1) px/s^2. No damping, no friction.
  * Motor "thrust" on "y" with gear 4 and ctrlrange [0, 1]: ctrl u gives +4 px/s^2 (the sidecar
    restricts it to {0, 1}).
  * x' = 5 comes from the start velocity qvel = (5, 0): nothing acts on "x", so it stays 5.
  * RK4 at timestep 0.2 s: exact (to round-off) for piecewise-constant acceleration, and the
    reference implementation's 0.2 s cost sampling; the bird moves 1 px in x per step, far
    less than the 50 px obstacle width.
  * The bird is a tiny sphere (radius 1e-3 px, contype 1, conaffinity 0) at world y = 0.
  * Obstacles, (x, y, width, height) of the reference implementation, are box geoms in group 3
    centred at (x + width/2, 0, y + height/2) with half-sizes (width/2, 10, height/2)
    (contype 0, conaffinity 1: they collide with the bird, never with each other):
      (175,450,50,100) (175,0,50,100) (175,150,50,200) (375,200,50,300) (375,0,50,100)
      (575,500,50,100) (575,0,50,125) (575,200,50,200) (775,200,50,400)
  * Start (50, 250, 0) with qvel (5, 0); goal box x in [900,1000], y in [150,250] (sidecar).
-->
<mujoco model="flappy">
  <option timestep="0.2" gravity="0 0 -1" integrator="RK4"/>
  <visual>
    <map znear="0.1" zfar="5000"/>
  </visual>
  <statistic center="500 0 300" extent="600"/>
  <default>
    <default class="obstacle">
      <geom type="box" group="3" contype="0" conaffinity="1" rgba="0.45 0.45 0.5 1"/>
    </default>
  </default>
  <worldbody>
    <geom name="screen" type="box" pos="500 20 300" size="500 1 300" contype="0" conaffinity="0" rgba="0.75 0.9 1 1"/>
    <geom name="goal" type="box" pos="950 15 200" size="50 1 50" contype="0" conaffinity="0" rgba="0.3 0.9 0.3 0.6"/>
    <geom name="obs1" class="obstacle" pos="200 0 500" size="25 10 50"/>
    <geom name="obs2" class="obstacle" pos="200 0 50" size="25 10 50"/>
    <geom name="obs3" class="obstacle" pos="200 0 250" size="25 10 100"/>
    <geom name="obs4" class="obstacle" pos="400 0 350" size="25 10 150"/>
    <geom name="obs5" class="obstacle" pos="400 0 50" size="25 10 50"/>
    <geom name="obs6" class="obstacle" pos="600 0 550" size="25 10 50"/>
    <geom name="obs7" class="obstacle" pos="600 0 62.5" size="25 10 62.5"/>
    <geom name="obs8" class="obstacle" pos="600 0 300" size="25 10 100"/>
    <geom name="obs9" class="obstacle" pos="800 0 400" size="25 10 200"/>
    <body name="bird">
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 0 1"/>
      <geom name="bird" type="sphere" size="0.001" contype="1" conaffinity="0" rgba="0.9 0.2 0.1 1"/>
      <geom name="bird_visual" type="sphere" size="8" contype="0" conaffinity="0" group="1" rgba="1 0.8 0.1 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="thrust" joint="y" gear="4" ctrlrange="0 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="50 250" qvel="5 0"/>
  </keyframe>
</mujoco>
