<!--
  The wall scene: a vertical wall x = -0.44 m beside the platform's path
  (normal +x), which only the tip touches. With the platform at x = 0 facing
  +y (theta = 0) and theta_1 = pi/2, link 2 points along -x, and the tip
  centre at theta_2 = -45 deg lies 0.6 cos(45 deg) = 0.424 m beside the
  column; with the tip radius 0.02 m the wall is at x = -0.444 m. Here J^1
  couples the platform (x, theta) with both arm joints.
-->
<mujoco model="mobile_manipulator_wall">
  <include file="robot.xml"/>
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" impratio="100"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.8 0.8 0.8" rgb2="0.6 0.6 0.6" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="10 10"/>
  </asset>
  <worldbody>
    <light pos="0 0 8" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="grid" contype="0" conaffinity="1" friction="1.0 0.005 0.0001"/>
    <geom name="surface" type="plane" pos="-0.444 0 1.7" zaxis="1 0 0" size="1.0 6 0.01" contype="0" conaffinity="2"
          rgba="0.3 0.5 0.9 0.35" friction="0 0 0"/>
  </worldbody>
</mujoco>
