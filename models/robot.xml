<!--
  The seed's Section IV mobile manipulator (its Fig. 2): a differential-drive
  platform with two driven wheels and two passive frictionless casters, and a
  2-link arm (joint 1 about the vertical, joint 2 pitching link 2 in the
  vertical plane). Included by the scene files, which add the floor and a
  contact surface.

  Conventions (seed-notes E10): the platform faces its local +y axis, so with
  yaw theta it moves along (-sin theta, cos theta) and the no-slip constraint
  reads x' cos(theta) + y' sin(theta) = 0. The right wheel sits at local
  x = +l, the left one at x = -l. Both wheel hinges point along -x, so a
  positive wheel rate drives the platform forward. theta_2 = 0 holds link 2
  horizontal; positive theta_2 raises the tip.

  Seed parameters (Section IV): m_p = m_1 = m_2 = 1 kg, I_w = I_p = I_1 = I_2 =
  1 kg m^2, d = l = r = 1 m, 2 l_1 = 1.0 m, 2 l_2 = 0.6 m. Deviations (each one
  also listed in the README's table):
  * wheel mass 1 kg: the seed gives I_w = 1 kg m^2 and no wheel mass; a wheel
    of radius r = 1 m cannot hold I_w = 1 kg m^2 with less than I_w / r^2 =
    1 kg (a thin ring), so the wheel is that ring: axial inertia 1, the two
    transverse inertias 0.5 each (the seed's "I = 0.5 kg m^2").
  * platform inertia about its horizontal axes 0.6 kg m^2 (the seed gives only
    I_p = 1 about the vertical; 0.6 + 0.6 >= 1 keeps the triangle inequality).
  * link inertias 1 kg m^2 about each principal axis at the link's centre of
    mass (the seed gives one number per link).
  * ballast, 5 kg, 0.75 m below the axle centre, and four casters, at
    (+-0.9, 2.0) m and (+-0.9, -1.0) m: the seed's 3 kg robot with its centre
    of mass about 1.3 m high lifts its wheels under the 10 N tip force and
    under the wheel motors' reaction torque (the motors push the chassis in
    pitch with the sum of the wheel torques, tens of N m with r = 1 m). The
    ballast keeps the driven wheels loaded (traction mu N r of about 38 N m
    per wheel); the casters put the tip's reach inside the support polygon and
    take the pitch reaction in both directions.
  * wheel collision shape: a sphere of radius r, touching the floor at one
    point (a cylinder touches at two rim points and adds a yaw scrub torque).
    It collides with the floor only.
  * contacts: wheel-floor and tip-surface contacts are stiffer than MuJoCo's
    default (time constant 5 ms, damping ratio 1, impedance 0.99); the caster
    contacts are softer (time constant 20 ms), so that on the flat floor the
    hyperstatic six-point support puts most of the weight on the driven
    wheels (about 38 N each at rest, the casters 3-7 N). All are set through
    mobman_mj/contact.py; the numbers below are that helper's output and a
    test checks that they match.

  Collision bits: contype/conaffinity 1 = floor contacts (wheels, casters);
  2 = tip on a surface. The surfaces are planes that only the tip touches;
  the rest of the robot passes through them.
-->
<mujoco model="mobile_manipulator">
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
    <default class="wheel_contact">
      <!-- priority 1: these parameters win over the floor's in a contact -->
      <geom type="sphere" contype="1" conaffinity="0" group="3" priority="1"
            condim="3" friction="1.0 0.005 0.0001" rgba="0.5 0.5 0.5 0.2"
            solref="0.005 1" solimp="0.99 0.99 0.001 0.5 2"/>
    </default>
    <default class="caster_contact">
      <!-- frictionless (condim 1) and priority 2, so the floor's friction is ignored -->
      <geom type="sphere" contype="1" conaffinity="0" group="3" priority="2"
            condim="1" friction="0 0 0" rgba="0.3 0.3 0.3 1"
            solref="0.02 1" solimp="0.99 0.99 0.001 0.5 2"/>
    </default>
  </default>

  <worldbody>
    <body name="platform" pos="0 0 1.0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.6 0.6 1.0"/>
      <geom name="chassis" class="visual" type="box" size="0.85 1.6 0.05" pos="0 0.5 0" rgba="0.25 0.45 0.7 1"/>
      <geom name="axle" class="visual" type="capsule" fromto="-1 0 0 1 0 0" size="0.04" rgba="0.2 0.2 0.2 1"/>
      <geom name="caster_R" class="caster_contact" size="0.1" pos="0.9 2.0 -0.9"/>
      <geom name="caster_L" class="caster_contact" size="0.1" pos="-0.9 2.0 -0.9"/>
      <geom name="caster_BR" class="caster_contact" size="0.1" pos="0.9 -1.0 -0.9"/>
      <geom name="caster_BL" class="caster_contact" size="0.1" pos="-0.9 -1.0 -0.9"/>
      <geom name="caster_R_fork" class="visual" type="capsule" fromto="0.9 2.0 -0.8 0.9 2.0 -0.05" size="0.03" rgba="0.2 0.2 0.2 1"/>
      <geom name="caster_L_fork" class="visual" type="capsule" fromto="-0.9 2.0 -0.8 -0.9 2.0 -0.05" size="0.03" rgba="0.2 0.2 0.2 1"/>
      <geom name="caster_BR_fork" class="visual" type="capsule" fromto="0.9 -1.0 -0.8 0.9 -1.0 -0.05" size="0.03" rgba="0.2 0.2 0.2 1"/>
      <geom name="caster_BL_fork" class="visual" type="capsule" fromto="-0.9 -1.0 -0.8 -0.9 -1.0 -0.05" size="0.03" rgba="0.2 0.2 0.2 1"/>

      <body name="ballast" pos="0 0 -0.75">
        <inertial pos="0 0 0" mass="5.0" diaginertia="0.1 0.1 0.1"/>
        <geom name="ballast" class="visual" type="box" size="0.3 0.3 0.1" rgba="0.4 0.4 0.4 1"/>
        <geom name="ballast_hanger" class="visual" type="capsule" fromto="0 0 0.1 0 0 0.7" size="0.03" rgba="0.2 0.2 0.2 1"/>
      </body>

      <body name="wheel_R" pos="1.0 0 0">
        <joint name="wheel_R" type="hinge" axis="-1 0 0"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="1.0 0.5 0.5"/>
        <geom name="wheel_R_contact" class="wheel_contact" size="1.0"/>
        <geom name="wheel_R_tire" class="visual" type="cylinder" size="1.0 0.04" zaxis="1 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="wheel_R_spoke" class="visual" type="box" size="0.05 0.9 0.05" rgba="0.8 0.8 0.2 1"/>
      </body>
      <body name="wheel_L" pos="-1.0 0 0">
        <joint name="wheel_L" type="hinge" axis="-1 0 0"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="1.0 0.5 0.5"/>
        <geom name="wheel_L_contact" class="wheel_contact" size="1.0"/>
        <geom name="wheel_L_tire" class="visual" type="cylinder" size="1.0 0.04" zaxis="1 0 0" rgba="0.1 0.1 0.1 1"/>
        <geom name="wheel_L_spoke" class="visual" type="box" size="0.05 0.9 0.05" rgba="0.8 0.8 0.2 1"/>
      </body>

      <!-- joint 1 at d = 1 m ahead of the axle, on top of the chassis -->
      <body name="link1" pos="0 1.0 0.05">
        <joint name="theta1" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0.5" mass="1.0" diaginertia="1.0 1.0 1.0"/>
        <geom name="link1" class="visual" type="capsule" fromto="0 0 0 0 0 1.0" size="0.05" rgba="0.85 0.45 0.2 1"/>
        <!-- joint 2 at the top of link 1 (2 l_1 = 1.0 m) -->
        <body name="link2" pos="0 0 1.0">
          <joint name="theta2" type="hinge" axis="1 0 0"/>
          <inertial pos="0 0.3 0" mass="1.0" diaginertia="1.0 1.0 1.0"/>
          <geom name="link2" class="visual" type="capsule" fromto="0 0 0 0 0.6 0" size="0.035" rgba="0.9 0.7 0.2 1"/>
          <site name="tip" pos="0 0.6 0" size="0.01"/>
          <!-- 2 l_2 = 0.6 m; massless tip sphere, frictionless by default; impedance 0.9: see contact.TIP -->
          <geom name="tip" type="sphere" size="0.02" pos="0 0.6 0" contype="2" conaffinity="0"
                priority="1" condim="1" friction="0 0 0" rgba="0.9 0.1 0.1 1" density="0"
                solref="0.005 1" solimp="0.9 0.9 0.001 0.5 2"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- direct torque motors; limits in N m -->
    <motor name="wheel_R" joint="wheel_R" ctrlrange="-60 60" ctrllimited="true"/>
    <motor name="wheel_L" joint="wheel_L" ctrlrange="-60 60" ctrllimited="true"/>
    <motor name="theta1" joint="theta1" ctrlrange="-40 40" ctrllimited="true"/>
    <motor name="theta2" joint="theta2" ctrlrange="-40 40" ctrllimited="true"/>
  </actuator>
</mujoco>
