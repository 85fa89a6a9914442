"""Faults and disturbances: what breaks a law, and how it recovers.

A scenario's ``[[faults]]`` entries (``kind``, ``start_s``, an optional ``end_s``, the kind's parameters with
units) become ``Fault`` objects (``registry.make``; the kinds in ``registry.KINDS``, ``mobman list --faults``).
Each acts where it belongs:

- an actuator fault (``actuator.py``) changes what the plant receives, between ``controller.compute`` and
  ``plant.actuate``;
- a sensor fault (``sensor.py``) changes what the controller sees, never the plant or the rows;
- a plant fault (``world.py``, with scene geometry from ``geometry.py``) changes the world through the plant's
  public methods.

``loop.run(faults=...)`` runs them through a ``FaultSchedule`` (``schedule.py``): each start and end is an event
(``fault_start``, ``fault_end``); ``FaultMetrics`` (``metrics.py``) is the sink that measures each fault's peak
error, recovery time and survival for metrics.json.
"""

from mobman_mj.errors import InvalidParameterError, ScenarioError
from mobman_mj.faults.base import (
    ACTUATOR,
    PLANT,
    SENSOR,
    ActuatorFault,
    Fault,
    FaultState,
    PlantFault,
    SensorFault,
    tag,
)
from mobman_mj.faults.metrics import FaultMetrics, from_trajectory
from mobman_mj.faults.registry import BUILTIN, KINDS, make
from mobman_mj.faults.schedule import FaultSchedule

__all__ = [
    "ACTUATOR", "BUILTIN", "KINDS", "PLANT", "SENSOR", "ActuatorFault", "Fault", "FaultMetrics", "FaultSchedule",
    "FaultState", "PlantFault", "SensorFault", "from_trajectory", "make", "scene_edits",
]  # fmt: skip


def scene_edits(faults, source: str = "") -> list:
    """The ``MjSpec`` edits the plant faults need (``Plant.from_mjcf(spec_edits=...)``), each with its fault's tag;
    a parameter the scene refuses (an edge axis off the surface plane) is a ``ScenarioError`` naming
    ``faults[i].<parameter>`` (in ``source``)."""

    def edit_of(i: int, f: PlantFault):
        def edit(spec) -> None:
            try:
                f.edit_spec(spec, tag(i))
            except InvalidParameterError as exc:
                raise ScenarioError(f"faults[{i}].{exc.name}", str(exc), source) from None

        return edit

    return [edit_of(i, f) for i, f in enumerate(faults) if isinstance(f, PlantFault)]
