<!--
  The world the user and the exo are placed in: floor, lights, cameras, and a treadmill belt (a long
  box on a slide joint driven by a velocity servo). The scene builder (exo_hri_bench/model/scene.py)
  attaches the human and the exo to it, and removes the belt in the suspended mode.
-->
<mujoco model="exo_hri_world">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="Euler" cone="elliptic"/>
  <size memory="4M"/>
  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="640" offheight="480"/>
    <!-- software (EGL/llvmpipe) rendering: a small shadow map and no multisampling keep a frame ~0.1 s -->
    <quality shadowsize="1024" offsamples="0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.28 0.3" rgb2="0.3 0.33 0.35" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="belt" rgba="0.1 0.1 0.1 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" material="grid" contype="0" conaffinity="0"/>
    <camera name="side" pos="0 -3.2 0.9" xyaxes="1 0 0 0 0 1" mode="fixed"/>
    <camera name="front" pos="3.2 0 0.9" xyaxes="0 1 0 0 0 1" mode="fixed"/>
    <body name="treadmill" pos="0 0 0">
      <joint name="belt" type="slide" axis="1 0 0" damping="0"/>
      <inertial pos="0 0 0" mass="20" diaginertia="1 1 1"/>
      <!-- 100 m of belt: at 0.6 m/s it lasts > 150 s before its end passes the user. -->
      <geom name="belt" type="box" pos="45 0 -0.01" size="50 0.4 0.01" material="belt" contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="belt" joint="belt" kv="2000" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
