"""Small MJCF models shared by several test files."""

# A box on a ground plane pushed by a motor: contacts that are dynamics, not obstacles
# (format with solver="Newton" or "PGS").
SLIDER_XML = """<mujoco model="slider">
  <option timestep="0.01" solver="{solver}"/>
  <worldbody>
    <geom name="ground" type="plane" size="5 5 0.1"/>
    <body name="box" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="r" type="hinge" axis="0 1 0"/>
      <geom name="box" type="box" size="0.1 0.1 0.1" mass="1" friction="0.8"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="x" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
"""
