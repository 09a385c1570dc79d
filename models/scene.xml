<!-- Scene for viewing: includes the robot, adds a floor-free backdrop and a camera. -->
<mujoco model="veloce scene">
  <include file="veloce.xml"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3"/>
    <global azimuth="120" elevation="-20"/>
  </visual>
  <worldbody>
    <camera name="front" pos="1.4 -1.4 -0.1" xyaxes="0.707 0.707 0 -0.2 0.2 0.96"/>
  </worldbody>
</mujoco>
