<!-- Living room, 6 m x 5 m: wooden floor, papered walls, a dinner table, a
     shelf, a sofa and a rug; all textured. The robot starts near the origin;
     the dinner table stands at x = 2.2 m. Lights cast no shadows by default
     (envs.scene turns shadows on when asked: they cost ~8x in CPU rendering).
     Sites: "table_top" (centre of the table's top surface, z up), "robot_start".
     Cameras: "external" (a corner view of robot and table) and "standalone" (a
     tripod camera looking at the table). -->
<mujoco model="living_room">
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35" specular="0.05 0.05 0.05"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.55 0.38 0.22" rgb2="0.48 0.32 0.18"
             width="512" height="512" mark="random" random="0.08" markrgb="0.35 0.22 0.12"/>
    <material name="floor" texture="floor" texrepeat="12 60" specular="0.1" reflectance="0"/>
    <texture name="wallpaper" type="2d" builtin="checker" rgb1="0.86 0.83 0.74"
             rgb2="0.80 0.77 0.68" width="256" height="256" mark="cross" markrgb="0.7 0.6 0.5"/>
    <material name="wall" texture="wallpaper" texrepeat="8 3" specular="0.05"/>
    <texture name="table_wood" type="2d" builtin="gradient" rgb1="0.62 0.44 0.28"
             rgb2="0.45 0.30 0.17" width="256" height="256" mark="random" random="0.05"
             markrgb="0.3 0.2 0.1"/>
    <material name="table_wood" texture="table_wood" texrepeat="3 2" specular="0.2"/>
    <texture name="tablecloth" type="2d" builtin="checker" rgb1="0.92 0.92 0.90"
             rgb2="0.78 0.84 0.90" width="256" height="256"/>
    <material name="tablecloth" texture="tablecloth" texrepeat="6 4" specular="0.05"/>
    <texture name="fabric" type="2d" builtin="checker" rgb1="0.25 0.33 0.45" rgb2="0.22 0.30 0.41"
             width="128" height="128" mark="random" random="0.15" markrgb="0.35 0.42 0.55"/>
    <material name="fabric" texture="fabric" texrepeat="6 3" specular="0.02"/>
    <texture name="rug" type="2d" builtin="checker" rgb1="0.55 0.15 0.12" rgb2="0.85 0.70 0.45"
             width="256" height="256" mark="edge" markrgb="0.2 0.1 0.05"/>
    <material name="rug" texture="rug" texrepeat="5 3"/>
    <texture name="shelf_wood" type="2d" builtin="gradient" rgb1="0.35 0.24 0.15"
             rgb2="0.25 0.16 0.09" width="128" height="128" mark="random" random="0.05"
             markrgb="0.15 0.1 0.05"/>
    <material name="shelf_wood" texture="shelf_wood" texrepeat="2 2"/>
    <texture name="books" type="2d" builtin="checker" rgb1="0.7 0.2 0.2" rgb2="0.2 0.4 0.7"
             width="64" height="64"/>
    <material name="books" texture="books" texrepeat="6 1"/>
  </asset>
  <worldbody>
    <light name="ceiling" pos="1.5 0 2.6" dir="0 0 -1" directional="false" diffuse="0.55 0.55 0.52"
           specular="0.1 0.1 0.1" attenuation="1 0 0" castshadow="false"/>
    <light name="window" pos="2.5 -2.4 2.0" dir="-0.2 0.8 -0.6" directional="true"
           diffuse="0.3 0.3 0.32" specular="0.05 0.05 0.05" castshadow="false"/>
    <geom name="floor" type="plane" size="3.5 3 0.1" pos="1 0 0" material="floor"/>
    <geom name="rug" type="box" size="0.9 0.6 0.002" pos="0.6 0 0.002" material="rug"
          contype="0" conaffinity="0"/>
    <geom name="wall_front" type="box" size="0.05 3 1.4" pos="4.5 0 1.4" material="wall"/>
    <geom name="wall_back" type="box" size="0.05 3 1.4" pos="-2.5 0 1.4" material="wall"/>
    <geom name="wall_left" type="box" size="3.5 0.05 1.4" pos="1 3 1.4" material="wall"/>
    <geom name="wall_right" type="box" size="3.5 0.05 1.4" pos="1 -3 1.4" material="wall"/>
    <!-- Dinner table: 1.2 m x 0.8 m top, surface at 0.74 m, with a cloth. -->
    <body name="dinner_table" pos="2.6 0 0">
      <geom name="table_top" type="box" size="0.4 0.6 0.02" pos="0 0 0.72" material="tablecloth"
            friction="0.8 0.01 0.0002"/>
      <geom name="table_leg_1" type="box" size="0.03 0.03 0.35" pos="0.34 0.54 0.35" material="table_wood"/>
      <geom name="table_leg_2" type="box" size="0.03 0.03 0.35" pos="-0.34 0.54 0.35" material="table_wood"/>
      <geom name="table_leg_3" type="box" size="0.03 0.03 0.35" pos="0.34 -0.54 0.35" material="table_wood"/>
      <geom name="table_leg_4" type="box" size="0.03 0.03 0.35" pos="-0.34 -0.54 0.35" material="table_wood"/>
      <site name="table_top" pos="0 0 0.74" size="0.01"/>
    </body>
    <!-- Shelf against the left wall. -->
    <body name="shelf" pos="1.2 2.75 0">
      <geom name="shelf_side_1" type="box" size="0.02 0.18 0.9" pos="-0.5 0 0.9" material="shelf_wood"/>
      <geom name="shelf_side_2" type="box" size="0.02 0.18 0.9" pos="0.5 0 0.9" material="shelf_wood"/>
      <geom name="shelf_board_1" type="box" size="0.5 0.18 0.015" pos="0 0 0.3" material="shelf_wood"/>
      <geom name="shelf_board_2" type="box" size="0.5 0.18 0.015" pos="0 0 0.8" material="shelf_wood"/>
      <geom name="shelf_board_3" type="box" size="0.5 0.18 0.015" pos="0 0 1.3" material="shelf_wood"/>
      <geom name="shelf_books_1" type="box" size="0.35 0.12 0.12" pos="-0.05 0 0.435" material="books"/>
      <geom name="shelf_books_2" type="box" size="0.25 0.12 0.14" pos="0.15 0 0.955" material="books"/>
    </body>
    <!-- Sofa against the right wall. -->
    <body name="sofa" pos="0.6 -2.45 0">
      <geom name="sofa_seat" type="box" size="0.9 0.4 0.22" pos="0 0 0.22" material="fabric"/>
      <geom name="sofa_back" type="box" size="0.9 0.1 0.4" pos="0 -0.32 0.6" material="fabric"/>
      <geom name="sofa_arm_1" type="box" size="0.1 0.4 0.32" pos="0.9 0 0.32" material="fabric"/>
      <geom name="sofa_arm_2" type="box" size="0.1 0.4 0.32" pos="-0.9 0 0.32" material="fabric"/>
    </body>
    <site name="robot_start" pos="0 0 0" size="0.01"/>
    <camera name="external" pos="0.2 -2.3 2.0" xyaxes="0.838 -0.546 0 0.219 0.335 0.916" fovy="55"/>
    <camera name="standalone" pos="2.6 -1.3 1.35" xyaxes="1 0 0 0 0.413 0.911" fovy="45"/>
  </worldbody>
</mujoco>
