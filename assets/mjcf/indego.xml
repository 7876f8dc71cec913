<!--
  Indego lower-limb exoskeleton, sagittal plane. No public model exists: this one is built from the
  facts in shared/REFERENCE.md §2. Measured facts: 5 modules (hip, 2 thighs, 2 shanks), powered
  sagittal hips and knees, ~12 kg. Assumptions (documented in exo_hri_bench/model/exo.py): segment
  masses hip 3.5 kg, thigh 2.5 kg, shank 1.2 kg; ranges hip -30..110 deg, knee 0..110 deg; motor
  torque limit 50 N m; PD gains; armature; joint damping.

  Frames: x forward, z up, joints about y. Hip flexion and knee flexion are positive. Link lengths
  here are the nominal ones (a 1.75 m user); exo.py adjusts them within the device's range.
  One kinematic tree rooted at hip_module, so Pinocchio can load the exo on its own.
-->
<mujoco model="indego">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="indego">
      <geom contype="0" conaffinity="0" group="1" rgba="0.15 0.17 0.2 1"/>
      <site group="4" size="0.012" rgba="0.9 0.6 0.1 1"/>
      <default class="hip_joint">
        <joint type="hinge" axis="0 -1 0" range="-0.5236 1.9199" damping="0.5" armature="0.05"/>
        <position kp="300" kv="10" forcerange="-50 50" ctrlrange="-0.5236 1.9199"/>
      </default>
      <default class="knee_joint">
        <joint type="hinge" axis="0 1 0" range="0 1.9199" damping="0.5" armature="0.05"/>
        <position kp="300" kv="10" forcerange="-50 50" ctrlrange="0 1.9199"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hip_module" childclass="indego">
      <inertial pos="-0.09 0 0.08" mass="3.5" diaginertia="0.04 0.02 0.04"/>
      <geom name="hip_module" type="box" pos="-0.09 0 0.08" size="0.04 0.17 0.07"/>
      <site name="belt_upper" pos="0 0 0.12"/>
      <site name="belt_lower" pos="0 0 -0.04"/>
      <body name="left_thigh" pos="0 0.17 0">
        <joint name="left_hip" class="hip_joint"/>
        <inertial pos="0 0 -0.17" mass="2.5" diaginertia="0.038 0.038 0.002"/>
        <geom name="left_thigh" type="capsule" fromto="0 0 0 0 0 -0.4244" size="0.025"/>
        <site name="left_thigh_cuff" pos="0 -0.17 -0.2122"/>
        <body name="left_shank" pos="0 0 -0.4244">
          <joint name="left_knee" class="knee_joint"/>
          <inertial pos="0 0 -0.17" mass="1.2" diaginertia="0.019 0.019 0.001"/>
          <geom name="left_shank" type="capsule" fromto="0 0 0 0 0 -0.4363" size="0.02"/>
          <site name="left_shank_cuff" pos="0 -0.17 -0.1745"/>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.17 0">
        <joint name="right_hip" class="hip_joint"/>
        <inertial pos="0 0 -0.17" mass="2.5" diaginertia="0.038 0.038 0.002"/>
        <geom name="right_thigh" type="capsule" fromto="0 0 0 0 0 -0.4244" size="0.025"/>
        <site name="right_thigh_cuff" pos="0 0.17 -0.2122"/>
        <body name="right_shank" pos="0 0 -0.4244">
          <joint name="right_knee" class="knee_joint"/>
          <inertial pos="0 0 -0.17" mass="1.2" diaginertia="0.019 0.019 0.001"/>
          <geom name="right_shank" type="capsule" fromto="0 0 0 0 0 -0.4363" size="0.02"/>
          <site name="right_shank_cuff" pos="0 0.17 -0.1745"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="left_hip" joint="left_hip" class="hip_joint"/>
    <position name="left_knee" joint="left_knee" class="knee_joint"/>
    <position name="right_hip" joint="right_hip" class="hip_joint"/>
    <position name="right_knee" joint="right_knee" class="knee_joint"/>
  </actuator>
</mujoco>
