"""TIAGo (PAL Robotics) as the seed's mobile manipulator: the ``tiago_no_hand.urdf`` of ``example-robot-data``.

The platform (PMB-2) is a differential drive: two driven wheels of radius 0.0985 m, 0.2022 m either
side of the base's centre (the URDF's ``wheel_*_joint`` origins and wheel cylinders), and four passive
casters (balls of 0.025 m; their swivel joints are fixed in this URDF). It faces its local +x axis:
positive wheel rates drive it forward. The arm has seven revolute joints; the wrist carries a
force/torque sensor (``wrist_ft_link``) and, in this URDF without a hand, a tool disc
(``wrist_ft_tool_link``), on which this testbed mounts its tip: a sphere of 0.01 m radius touching
the disc's outer face (the disc's axis is its link's x axis, half-thickness 0.004875 m).

Held joints:

* the head (``head_1_joint``, ``head_2_joint``) at 0: it takes no part in the task;
* the torso lift (``torso_lift_joint``) at 0.15 m. TIAGo's lift is a position-controlled screw drive
  (0.07 m/s at most, 2000 N, a 1000 N s/m damper in the URDF), not a torque-controlled joint;
  as a generalised coordinate it would add a redundant prismatic joint with a damper that no
  nominal model has. Held, the arm is the seed's chain of revolute joints, as the real robot is
  run when it manipulates.

The table: its top at 0.72 m (a standard table), to the robot's right and along its direction of
travel, its near edge 0.4 m from the base's centre (the base's radius is about 0.27 m). The arm
reaches it at ``press_configuration`` with the tool pointing straight down, the tip centre at
(0.25, -0.6, 0.73) m in the platform's frame, every joint at least 0.25 rad inside its limits
(inverse kinematics on the nominal model; ``tests/test_tiago.py`` checks the contact).
"""

from __future__ import annotations

from mobman_mj.robots.description import RobotDescription, Surface

#: The URDF's collision meshes that MuJoCo cannot read (COLLADA) are replaced by one primitive per link,
#: fitted by MuJoCo to that link's visual mesh (its axis-aligned bounding box in the mesh's principal
#: frame, ``compiler.fitaabb``). Boxes for the block-shaped links, cylinders for the motor modules, capsules
#: for the long links.
COLLISION_PRIMITIVES = (
    ("torso_lift_link", "box"),  # the lift's column with the arm's mounting bracket
    ("head_1_link", "box"),  # the pan module
    ("head_2_link", "box"),  # the camera head
    ("arm_1_link", "cylinder"),  # shoulder motor module
    ("arm_2_link", "cylinder"),  # shoulder motor module
    ("arm_3_link", "capsule"),  # upper arm
    ("arm_4_link", "capsule"),  # forearm
    ("arm_5_link", "cylinder"),  # wrist motor module
    ("arm_6_link", "cylinder"),  # wrist motor module
)

TIAGO = RobotDescription(
    name="tiago",
    package="example-robot-data",
    urdf_file="tiago_no_hand.urdf",
    platform_body="base_footprint",
    forward_axis="x",
    wheel_joints=("wheel_right_joint", "wheel_left_joint"),
    wheel_radius_m=0.0985,
    wheel_track_m=0.4044,
    caster_bodies=(
        "caster_front_right_2_link",
        "caster_front_left_2_link",
        "caster_back_right_2_link",
        "caster_back_left_2_link",
    ),
    arm_joints=tuple(f"arm_{i}_joint" for i in range(1, 8)),
    held_joints=(("torso_lift_joint", 0.15), ("head_1_joint", 0.0), ("head_2_joint", 0.0)),
    sensor_body="wrist_ft_link",
    tool_body="wrist_ft_tool_link",
    tip_offset_m=(0.014875, 0.0, 0.0),
    tip_radius_m=0.01,
    surface=Surface(height_m=0.72, centre_xy_m=(0.25, -0.7), half_size_xy_m=(2.0, 0.3)),
    press_configuration=(0.247124, 0.589315, 0.040616, 1.354853, -1.524004, 0.806187, 0.192137),
    collision_primitives=COLLISION_PRIMITIVES,
)
