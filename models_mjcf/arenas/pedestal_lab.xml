<!-- Align-and-track work cell [004 §5.4.1]: a table, a pedestal for the
     arm at its near side (site "arm_mount", z up, 0.9 m high), and a
     stand-alone camera "standalone" on a tripod looking at the table top
     (eye-to-hand). Sites: "table_top" (centre of the top surface). -->
<mujoco model="pedestal_lab">
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0.05 0.05 0.05"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="lab_floor" type="2d" builtin="checker" rgb1="0.45 0.45 0.47" rgb2="0.38 0.38 0.40"
             width="512" height="512" mark="random" random="0.05" markrgb="0.25 0.25 0.25"/>
    <material name="lab_floor" texture="lab_floor" texrepeat="10 10"/>
    <texture name="lab_wall" type="2d" builtin="checker" rgb1="0.80 0.82 0.85" rgb2="0.74 0.76 0.80"
             width="256" height="256" mark="edge" markrgb="0.6 0.6 0.65"/>
    <material name="lab_wall" texture="lab_wall" texrepeat="6 3"/>
    <texture name="bench" type="2d" builtin="gradient" rgb1="0.70 0.62 0.50" rgb2="0.55 0.47 0.36"
             width="256" height="256" mark="random" random="0.05" markrgb="0.4 0.3 0.2"/>
    <material name="bench" texture="bench" texrepeat="3 2"/>
    <texture name="pedestal" type="2d" builtin="checker" rgb1="0.3 0.3 0.32" rgb2="0.26 0.26 0.28"
             width="64" height="64" mark="edge" markrgb="0.1 0.1 0.1"/>
    <material name="pedestal" texture="pedestal" texrepeat="2 4"/>
  </asset>
  <worldbody>
    <light name="ceiling" pos="0.6 0 2.6" dir="0 0 -1" diffuse="0.55 0.55 0.52" castshadow="false"/>
    <light name="window" pos="1.5 -2 2" dir="-0.3 0.7 -0.6" directional="true" diffuse="0.3 0.3 0.32"
           castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="lab_floor"/>
    <geom name="wall_front" type="box" size="0.05 3 1.4" pos="2.2 0 1.4" material="lab_wall"/>
    <geom name="wall_left" type="box" size="3 0.05 1.4" pos="0 2.2 1.4" material="lab_wall"/>
    <body name="dinner_table" pos="0.75 0 0">
      <geom name="table_top" type="box" size="0.4 0.6 0.02" pos="0 0 0.72" material="bench"
            friction="0.8 0.01 0.0002"/>
      <geom name="table_leg_1" type="box" size="0.03 0.03 0.35" pos="0.34 0.54 0.35" material="pedestal"/>
      <geom name="table_leg_2" type="box" size="0.03 0.03 0.35" pos="-0.34 0.54 0.35" material="pedestal"/>
      <geom name="table_leg_3" type="box" size="0.03 0.03 0.35" pos="0.34 -0.54 0.35" material="pedestal"/>
      <geom name="table_leg_4" type="box" size="0.03 0.03 0.35" pos="-0.34 -0.54 0.35" material="pedestal"/>
      <site name="table_top" pos="0 0 0.74" size="0.01"/>
    </body>
    <body name="pedestal" pos="0 0 0">
      <geom name="pedestal" type="cylinder" size="0.12 0.45" pos="0 0 0.45" material="pedestal"/>
      <site name="arm_mount" pos="0 0 0.9005"/>
    </body>
    <camera name="standalone" pos="0.75 -1.1 1.5" xyaxes="1 0 0 0 0.568 0.823" fovy="45"/>
    <camera name="external" pos="-0.9 -1.6 1.8" xyaxes="0.764 -0.645 0 0.278 0.329 0.902" fovy="55"/>
  </worldbody>
</mujoco>
