<!-- Parallel-jaw gripper with an eye-in-hand camera. Frame: origin at the wrist
     flange, z = approach direction (out of the wrist), x = closing direction.
     Fingers slide symmetrically (joint equality); one position actuator on the
     tendon q_left + q_right closes them with a force bounded by its forcerange
     (set at run time: the grip force). Tool centre point: site "tcp", between
     the pads, 0.125 m from the flange.
     Hand camera "hand_camera": 0.07 m off the approach axis (-y), looking along
     +z tilted 10 deg towards the axis (its axis crosses the approach axis about
     0.4 m ahead), image up = away from the fingers, so the fingertips show at the
     bottom edge; vertical field of view 60 deg. -->
<mujoco model="parallel_gripper">
  <asset>
    <material name="gripper_body" rgba="0.25 0.26 0.28 1" specular="0.4"/>
    <material name="pad" rgba="0.08 0.08 0.08 1"/>
    <material name="camera_housing" rgba="0.05 0.05 0.06 1"/>
  </asset>
  <default>
    <geom contype="1" conaffinity="1" condim="4"/>
    <default class="finger">
      <joint type="slide" axis="1 0 0" range="0 0.06" damping="60" armature="0.01"/>
      <geom type="box" material="gripper_body" friction="1.2 0.02 0.0005"/>
    </default>
  </default>
  <worldbody>
    <body name="palm" gravcomp="1">
      <geom name="flange" type="cylinder" size="0.035 0.01" pos="0 0 0.01" material="gripper_body"
            mass="0.1"/>
      <geom name="palm" type="box" size="0.075 0.03 0.02" pos="0 0 0.04" material="gripper_body"
            mass="0.4"/>
      <geom name="camera_housing" type="box" size="0.02 0.015 0.02" pos="0 -0.07 0.025"
            material="camera_housing" mass="0.05"/>
      <camera name="hand_camera" pos="0 -0.07 0.046" xyaxes="1 0 0 0 -0.98481 0.17365"
              fovy="60"/>
      <site name="tcp" pos="0 0 0.125" size="0.005" rgba="1 0 0 0" group="4"/>
      <site name="flange" pos="0 0 0" size="0.005" rgba="0 1 0 0" group="4"/>
      <body name="finger_left" pos="-0.066 0 0" gravcomp="1">
        <joint name="finger_left" class="finger"/>
        <geom name="finger_left" class="finger" size="0.006 0.022 0.045" pos="0 0 0.105"
              mass="0.05"/>
      </body>
      <body name="finger_right" pos="0.066 0 0" gravcomp="1">
        <joint name="finger_right" class="finger" axis="-1 0 0"/>
        <geom name="finger_right" class="finger" size="0.006 0.022 0.045" pos="0 0 0.105"
              mass="0.05"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="closure">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>
  <actuator>
    <position name="grip" tendon="closure" kp="2000" ctrlrange="0 0.12"
              forcerange="-40 40"/>
  </actuator>
</mujoco>
