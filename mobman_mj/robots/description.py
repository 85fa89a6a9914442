"""A robot described once: where its URDF (or MJCF) comes from, and which of its parts play which role.

Both engines are built from this record (``mujoco_model.py``, ``pinocchio_model.py``); nothing about
the robot is typed anywhere else. Units: m, rad, kg, N.

The seed's structure (its eq. (1)-(8)): a differential-drive platform (``platform_body``, two driven
wheels of radius ``wheel_radius_m`` a track ``wheel_track_m`` apart, passive casters), an arm of
``len(arm_joints)`` joints, and a tip that stays on one plane (the ``surface``). Joints of the URDF
that are neither wheels nor arm joints are ``held_joints``: welded at the value given, in both
engines (MuJoCo: the joint is removed and its child body placed at that value; Pinocchio:
``buildReducedModel``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mobman_mj.errors import InvalidParameterError, UnknownNameError

#: the primitive shapes a link's unreadable collision mesh may become
PRIMITIVES = ("box", "cylinder", "capsule", "ellipsoid")


@dataclass(frozen=True)
class Surface:
    """A horizontal table top that only the tip touches.

    height_m: world z of the top (m). centre_xy_m: the table's centre in the world with the robot
    at its start pose (m). half_size_xy_m: half its length and depth (m). thickness_m: of the
    table's slab (m).
    """

    height_m: float
    centre_xy_m: tuple[float, float]
    half_size_xy_m: tuple[float, float]
    thickness_m: float = 0.04


@dataclass(frozen=True)
class RobotDescription:
    """One robot: its source URDF and the role of each of its parts.

    name: the registry key (``mobman check --robot NAME``).
    package, urdf_file: the installed distribution holding the URDF, and the file's name in it; or
    urdf_path: the URDF file itself (absolute; a description file's ``urdf``, relative to that file).
    platform_body: the URDF's root link; it carries MuJoCo's free joint and Pinocchio's planar joint.
    forward_axis: the platform's axis along which positive wheel rates drive it ("x" or "y").
    wheel_joints: (right, left) driven wheel joints.
    wheel_radius_m, wheel_track_m: wheel radius, and distance between the two wheels' contact points.
    caster_bodies: the links that carry the casters' balls (the URDF's caster collision spheres).
    arm_joints: the arm's joints, base to tip, in the order of the generalised coordinates.
    held_joints: (joint, value) pairs welded at that value (rad or m).
    sensor_body: the link at whose origin the wrist force/torque sensor measures (its subtree is
        "beyond the sensor").
    tool_body: the link that carries the tip.
    tip_offset_m: the tip sphere's centre in ``tool_body``'s frame (m); the tip frame is there.
    tip_radius_m: the tip sphere's radius (m).
    surface: the table.
    press_configuration: arm joint values (rad) at which the tip sphere touches the table top with
        the robot at its start pose (the pose all ``surface`` numbers refer to).
    collision_primitives: (link, "box" | "cylinder" | "capsule" | "ellipsoid") for each link whose
        collision meshes MuJoCo cannot read: one primitive replaces them, fitted to the link's visual mesh.
    press_seed: where ``press_configuration`` was solved from (``robots.press``), or () where it was given.
    source: the description file it was read from ("" for one built in code), for messages.
    mjcf_path: a robot written in MJCF (the seed's 2-link robot): its MJCF file (absolute), instead of a URDF. Its
        scenes hold its floor and surface; such a robot has no ``surface`` (None) and these fields instead:
    scenes: (name, MJCF file) pairs: the worlds a scenario's ``scene`` chooses from, each the robot with its floor
        and a geom ``surface`` (a plane: the table or the wall it presses).
    wheel_geoms, caster_geoms: the driven wheels' (right, left) and the casters' contact geoms.
    tip_geom: the tip sphere (on ``tool_body``; its centre and radius are ``tip_offset_m`` and ``tip_radius_m``).
    """

    name: str
    platform_body: str
    forward_axis: str
    wheel_joints: tuple[str, str]
    wheel_radius_m: float
    wheel_track_m: float
    caster_bodies: tuple[str, ...]
    arm_joints: tuple[str, ...]
    held_joints: tuple[tuple[str, float], ...]
    sensor_body: str
    tool_body: str
    tip_offset_m: tuple[float, float, float]
    tip_radius_m: float
    surface: Surface | None
    press_configuration: tuple[float, ...]
    collision_primitives: tuple[tuple[str, str], ...] = ()
    package: str = ""
    urdf_file: str = ""
    urdf_path: str = ""
    press_seed: tuple[float, ...] = ()
    source: str = ""
    mjcf_path: str = ""
    scenes: tuple[tuple[str, str], ...] = ()
    wheel_geoms: tuple[str, ...] = ()
    caster_geoms: tuple[str, ...] = ()
    tip_geom: str = ""

    def __post_init__(self) -> None:
        given = [bool(self.urdf_path), bool(self.package or self.urdf_file), bool(self.mjcf_path)]
        if sum(given) != 1 or bool(self.package) != bool(self.urdf_file):
            raise InvalidParameterError(
                f"{self.name}.urdf", (self.urdf_path, self.package, self.urdf_file, self.mjcf_path),
                "give one of urdf_path, both package and urdf_file, or mjcf_path",
            )  # fmt: skip
        if self.mjcf_path:
            if not self.scenes or len(self.wheel_geoms) != 2 or not self.tip_geom or self.surface is not None:
                raise InvalidParameterError(f"{self.name}.mjcf_path", self.mjcf_path, "a robot written in MJCF "
                                            "needs scenes, two wheel_geoms and a tip_geom, and no surface")  # fmt: skip
        elif self.surface is None:
            raise InvalidParameterError(f"{self.name}.surface", None, "a robot read from a URDF needs its table")
        if self.forward_axis not in ("x", "y"):
            raise InvalidParameterError(f"{self.name}.forward_axis", self.forward_axis, "must be 'x' or 'y'")
        for field_name in ("wheel_radius_m", "wheel_track_m", "tip_radius_m"):
            value = getattr(self, field_name)
            if not value > 0:
                raise InvalidParameterError(f"{self.name}.{field_name}", value, "must be positive")
        if len(self.press_configuration) != len(self.arm_joints):
            raise InvalidParameterError(
                f"{self.name}.press_configuration",
                self.press_configuration,
                f"needs one value per arm joint ({len(self.arm_joints)})",
            )
        for link, kind in self.collision_primitives:
            if kind not in PRIMITIVES:
                raise InvalidParameterError(
                    f"{self.name}.collision_primitives[{link}]", kind, f"must be one of {PRIMITIVES}"
                )
        names = [*self.wheel_joints, *self.arm_joints, *(j for j, _ in self.held_joints)]
        if len(set(names)) != len(names):
            raise InvalidParameterError(f"{self.name} joints", names, "a joint has two roles")

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """The joints with a motor: the wheels (right, left), then the arm's joints."""
        return (*self.wheel_joints, *self.arm_joints)

    @property
    def urdf_name(self) -> str:
        """The model file's name (for messages)."""
        return self.urdf_file or Path(self.urdf_path or self.mjcf_path).name

    @property
    def is_mjcf(self) -> bool:
        """Whether the robot is written in MJCF (its scenes hold the floor and the surface)."""
        return bool(self.mjcf_path)

    def scene(self, name: str) -> Path:
        """The MJCF file of scene ``name`` of a robot written in MJCF; an unknown name lists its scenes."""
        scenes = dict(self.scenes)
        if name not in scenes:
            raise UnknownNameError(f"scene of {self.name}", name, scenes)
        return Path(scenes[name])

    @property
    def held(self) -> dict[str, float]:
        """The held joints and their values."""
        return dict(self.held_joints)
