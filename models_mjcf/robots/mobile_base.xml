<!-- Holonomic mobile base: footprint and height of a service platform like the
     XR4000 of [004 §6.1] (diameter 0.6 m, deck at 0.76 m). Planar x, y and
     yaw joints in the world frame, each velocity-controlled; the arm attaches at
     site "arm_mount" (front of the deck, z up). -->
<mujoco model="mobile_base">
  <asset>
    <texture name="base_shell" type="2d" builtin="checker" rgb1="0.82 0.82 0.80"
             rgb2="0.70 0.72 0.74" width="256" height="256" mark="random" random="0.04"
             markrgb="0.2 0.2 0.2"/>
    <material name="base_shell" texture="base_shell" texrepeat="4 2" specular="0.2"/>
    <material name="bumper" rgba="0.12 0.12 0.14 1"/>
    <material name="marker" rgba="0.9 0.5 0.1 1"/>
  </asset>
  <default>
    <joint damping="0"/>
  </default>
  <worldbody>
    <body name="base">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <!-- shell: bottom 15 mm above the floor so the planar joints do not rub it -->
      <geom name="shell" type="cylinder" size="0.3 0.3725" pos="0 0 0.3875"
            material="base_shell" mass="100"/>
      <geom name="bumper" type="cylinder" size="0.305 0.04" pos="0 0 0.08" material="bumper"
            mass="5"/>
      <geom name="front_marker" type="box" size="0.02 0.1 0.02" pos="0.29 0 0.55"
            material="marker" mass="0.1" contype="0" conaffinity="0"/>
      <site name="arm_mount" pos="0.12 0 0.7605"/>
      <site name="base_frame" pos="0 0 0" size="0.02"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="20000" ctrlrange="-0.6 0.6" forcerange="-2000 2000"/>
    <velocity name="vy" joint="y" kv="20000" ctrlrange="-0.6 0.6" forcerange="-2000 2000"/>
    <velocity name="wz" joint="yaw" kv="2000" ctrlrange="-1.2 1.2" forcerange="-500 500"/>
  </actuator>
</mujoco>
