"""Real robots, each described once (``description.RobotDescription``) and built in both engines at run time.

``ROBOTS`` maps a name to its description; ``get(name)`` looks one up. The models come from installed
packages (the ``robots`` extra: ``pip install 'mobman-mj[robots]'``), never from copies in this repository.

| module | job |
|---|---|
| ``description.py`` | the record: platform, wheels, casters, arm, held joints, sensor, tool and tip, table |
| ``tiago.py`` | TIAGo's record |
| ``urdf.py`` | find the URDF in its installed package; the text both engines read (with its repairs) |
| ``mujoco_model.py`` | the MuJoCo plant (MjSpec from MuJoCo's URDF import) |
| ``pinocchio_model.py`` | the Pinocchio nominal model (planar root, held joints locked) |
| ``engines.py`` | both engines and the map between their states (``mobman check --robot``) |
| ``wrist_force.py`` | the wrist force/torque sensor against the tip's contact force, pressing on the table |
| ``plant.py`` | the MuJoCo plant behind the loop's interface: measurement (wrist sensor), torques, steps |
| ``setup.py`` | the robot as the seed's Section II: its sizes, the dependent joint, the nominal reduction, q0 |
| ``bench.py`` | one ``mj_step`` of a robot against the testbed's 2-link robot |
"""

from __future__ import annotations

from mobman_mj.errors import UnknownNameError
from mobman_mj.robots.description import RobotDescription, Surface
from mobman_mj.robots.tiago import TIAGO

ROBOTS: dict[str, RobotDescription] = {TIAGO.name: TIAGO}

__all__ = ["ROBOTS", "RobotDescription", "Surface", "get", "registered"]


def registered() -> tuple[str, ...]:
    """The names of the described robots."""
    return tuple(ROBOTS)


def get(name: str) -> RobotDescription:
    """The description of robot ``name``; an unknown name is an ``UnknownNameError`` listing the robots."""
    if name not in ROBOTS:
        raise UnknownNameError("robot", name, ROBOTS)
    return ROBOTS[name]
