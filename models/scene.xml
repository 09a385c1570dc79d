<!-- Scene for viewing (veloce render, veloce view): the robot (veloce.xml, unchanged) under a
     gradient sky, over a floor, lit by a key and a fill light, with four named cameras.
     Nothing here touches the dynamics: the floor and lights have no mass and contacts stay off. -->
<mujoco model="veloce scene">
  <include file="veloce.xml"/>
  <statistic center="0 0 -0.36" extent="1.0"/>
  <visual>
    <headlight diffuse="0.2 0.2 0.2" ambient="0.2 0.2 0.2" specular="0.05 0.05 0.05"/>
    <global azimuth="120" elevation="-16" offwidth="1920" offheight="1088"/>
    <quality shadowsize="2048" offsamples="4"/>
    <map znear="0.01" zfar="20" shadowclip="1.5"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.8 0.86 0.94" rgb2="0.36 0.44 0.54"
             width="512" height="3072"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.6 0.62 0.64" rgb2="0.52 0.54 0.56"
             width="512" height="512" mark="edge" markrgb="0.45 0.47 0.5"/>
    <material name="floor" texture="grid" texrepeat="6 6" reflectance="0"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1.2 1.2 0.05" pos="0 0 -0.85" material="floor"/>
    <light name="key" pos="1.2 -1.6 1.5" dir="-0.45 0.6 -0.66" directional="true"
           diffuse="0.4 0.4 0.4" specular="0.2 0.2 0.2" castshadow="true"/>
    <light name="fill" pos="-1.5 1.0 0.5" dir="0.8 -0.5 -0.3" directional="true"
           diffuse="0.25 0.25 0.28" specular="0 0 0" castshadow="false"/>
    <!-- front: the whole robot and workspace (the default of veloce render) -->
    <camera name="front" pos="0.6152 -1.0656 -0.0272"
            xyaxes="0.8660 0.5000 0 -0.1378 0.2387 0.9613" fovy="45"/>
    <!-- side: nearly level with the plate, for the vertical moves (the robot over the
         Appendix 6 path fills 82 % of the frame's height: tests/test_render.py) -->
    <camera name="side" pos="1.1698 0.3135 -0.2196"
            xyaxes="-0.2588 0.9659 0 -0.0674 -0.0181 0.9976" fovy="45"/>
    <!-- top: straight down from above the base, the whole robot in view (the base drawn
         translucent by the render stage, so the plate shows through it) -->
    <camera name="top" pos="0 0 0.95" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <!-- plate: close-up that follows the travelling plate and the screw -->
    <camera name="plate" pos="0.3495 -0.4166 -0.3964" mode="targetbody" target="plate_lower"
            fovy="45"/>
  </worldbody>
</mujoco>
