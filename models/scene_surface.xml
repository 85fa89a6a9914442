<!--
  The paper's scene (seed Section IV, reading E6): a horizontal surface placed
  where the tip touches it at theta_2* = -30 deg, so that the constraint
  h = z_tip - c depends on theta_2 alone (J^1 = [0 0 0 *]).
  Joint 2 sits at z = 1.0 + 0.05 + 1.0 = 2.05 m; the tip centre at
  theta_2* = -30 deg is 0.6 sin(30 deg) = 0.3 m below it, at 1.75 m; the tip
  sphere's radius is 0.02 m, so the surface is at z = 1.73 m.
-->
<mujoco model="mobile_manipulator_surface">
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
    <!-- the surface: an infinite plane, normal +z, that only the tip touches -->
    <geom name="surface" type="plane" pos="0 0 1.73" size="4 4 0.01" contype="0" conaffinity="2"
          rgba="0.3 0.8 0.4 0.35" friction="0 0 0"/>
  </worldbody>
</mujoco>
