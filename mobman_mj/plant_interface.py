"""What the closed loop needs of a plant: the interface every engine implements (MuJoCo's ``plant.Plant``).

The loop never touches a plant's private fields; per step it calls, in order::

    plant.time                       # s
    plant.measure_flat(mb)           # the true measurement into mb, laid out by measurement.layout(dims)
    plant.actuate(tau, force_world)  # torques (4,) N m clipped to the actuators' ranges; a world force (3,) N on
                                     # the platform, or (0,) for none; returns whether a torque was clipped
    plant.tau_applied                # (4,) N m, the clipped torques of this step
    plant.qpos                       # (nq,) the configuration kept in the rows (the 3D scene poses from it)
    plant.advance()                  # one timestep; False if the simulation became unstable

and once per run ``plant.reset(q0, qd0)`` (nominal coordinates (7,), rates (7,)); ``timestep`` (s), ``nq``,
``tau_min``/``tau_max`` (4,) N m, and ``set_payload_mass(kg)`` for payload steps. Plant faults (``faults/world.py``)
need more of a plant: MuJoCo's ``Plant`` has them (``push_platform``, ``wheel_positions``, ``wheel_friction``,
``set_wheel_friction``, ``use_surface``; the ideal plant ``push_platform``); the actuator and sensor faults need
nothing more.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

#: the engines a scenario's ``[plant] engine`` may choose: MuJoCo's physics (plant.Plant) and the seed's ideal
#: world (ideal.IdealPlant)
ENGINES = ("mujoco", "ideal")


@runtime_checkable
class PlantInterface(Protocol):
    """A plant the loop can run (see the module docstring for the order of the calls and the units)."""

    tau_min: np.ndarray
    tau_max: np.ndarray

    @property
    def timestep(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def nq(self) -> int: ...
    @property
    def qpos(self) -> np.ndarray: ...
    @property
    def tau_applied(self) -> np.ndarray: ...

    def reset(self, q: np.ndarray, qd: np.ndarray) -> None: ...
    def measure_flat(self, mb: np.ndarray) -> np.ndarray: ...
    def actuate(self, tau: np.ndarray, force_world: np.ndarray) -> bool: ...
    def advance(self) -> bool: ...
    def set_payload_mass(self, mass_kg: float) -> None: ...
