"""Plant faults: the world changes. Each acts through the MuJoCo plant's public methods (``plant.Plant``):
``push_platform`` (a force on the platform's centre of mass, on top of the scenario's disturbance),
``wheel_positions`` and ``set_wheel_friction`` (the wheels' grip), ``use_surface`` (the surface's geometry, built
by ``geometry.py``), ``set_payload_mass``; the ideal world's plant (``ideal.IdealPlant``) has ``push_platform`` and
``set_payload_mass`` too. Forces are in the world frame (x, y; N), positions in m."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.faults import geometry
from mobman_mj.faults.base import FaultState, PlantFault, param


@dataclass(frozen=True, kw_only=True)
class Impulse(PlantFault):
    """A push on the platform: ``impulse_ns`` (N s) delivered as a constant force over ``duration_s`` (a
    collision, a kick). The force is impulse / (the window's whole steps x dt), so the impulse is exact."""

    kind = "impulse"
    example: ClassVar[dict[str, Any]] = {"impulse_ns": [5.0, 0.0], "duration_s": 0.02}
    summary = "a push on the platform (N s) over a short time"
    needs_mujoco = False  # push_platform: the ideal world has it too
    duration_param = "duration_s"
    impulse_ns: tuple[float, float] = param(unit="N s", doc="world x, y", length=2, minimum=-1e4, maximum=1e4)
    duration_s: float = param(0.02, unit="s", doc="how long the push lasts", minimum=0.0, maximum=1.0, strict=True)

    def begin(self, st: FaultState, plant: Any) -> None:
        first, stop = self.window_steps(st.dt)
        span = (stop - first) * st.dt
        st.force = np.array([self.impulse_ns[0] / span, self.impulse_ns[1] / span, 0.0])

    def act(self, st: FaultState, t: float, plant: Any) -> None:
        plant.push_platform(st.force)

    def finish(self, st: FaultState, plant: Any) -> None:
        plant.push_platform(None)


@dataclass(frozen=True, kw_only=True)
class StepForce(PlantFault):
    """A constant force on the platform over the window (a tow, a slope, someone leaning on it)."""

    kind = "step_force"
    example: ClassVar[dict[str, Any]] = {"force_n": [20.0, 0.0]}
    summary = "a constant force on the platform"
    needs_mujoco = False  # push_platform: the ideal world has it too
    force_n: tuple[float, float] = param(unit="N", doc="world x, y", length=2, minimum=-1e4, maximum=1e4)

    def begin(self, st: FaultState, plant: Any) -> None:
        st.force = np.array([*self.force_n, 0.0])

    def act(self, st: FaultState, t: float, plant: Any) -> None:
        plant.push_platform(st.force)

    def finish(self, st: FaultState, plant: Any) -> None:
        plant.push_platform(None)


@dataclass(frozen=True, kw_only=True)
class FrictionPatch(PlantFault):
    """A rectangle of the floor where the wheels' sliding friction drops to ``friction`` (ice, oil, a wet
    tile): while a wheel's centre is above it, that wheel's contact uses the low coefficient (the wheels' contact
    parameters win over the floor's), and the wheel slips when its torque exceeds what the grip carries."""

    kind = "friction_patch"
    on_described_robots = False
    example: ClassVar[dict[str, Any]] = {"x_m": [-10.0, 10.0], "y_m": [-10.0, 10.0], "friction": 0.05}
    summary = "a patch of the floor where the wheels' friction is low"
    x_m: tuple[float, float] = param(unit="m", doc="world x range [from, to]", length=2, minimum=-1e3, maximum=1e3)
    y_m: tuple[float, float] = param(unit="m", doc="world y range [from, to]", length=2, minimum=-1e3, maximum=1e3)
    friction: float = param(unit="1", doc="the wheels' sliding friction on the patch", minimum=0.0, maximum=10.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("x_m", "y_m"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise InvalidParameterError(name, [lo, hi], "must be [from, to] with from < to (m)")

    def edit_spec(self, spec: Any, tag: str) -> None:
        geometry.add_floor_patch(spec, tag, x_m=self.x_m, y_m=self.y_m)

    def begin(self, st: FaultState, plant: Any) -> None:
        st.nominal = plant.wheel_friction.copy()
        st.on = [False, False]

    def act(self, st: FaultState, t: float, plant: Any) -> None:
        (x0, x1), (y0, y1) = self.x_m, self.y_m
        pos = plant.wheel_positions()
        for i in range(2):
            on = x0 <= pos[i, 0] <= x1 and y0 <= pos[i, 1] <= y1
            if on != st.on[i]:
                plant.set_wheel_friction(i, self.friction if on else st.nominal[i])
                st.on[i] = on

    def finish(self, st: FaultState, plant: Any) -> None:
        for i in range(2):
            plant.set_wheel_friction(i, st.nominal[i])


_AXIS = param(unit="", doc="the world axis across the edge (in the surface plane)", choices=("x", "y", "z"))


@dataclass(frozen=True, kw_only=True)
class SurfaceStep(PlantFault):
    """The surface beyond an edge is raised (height_m > 0) or lowered (< 0): the tip must climb or drop the step
    while the nominal model still has the plane (its h(q) is off by height_m beyond the edge; the reduction's
    guard trips beyond 1 cm). Place the edge ahead of the tip at start_s (a step that appears under the tip
    would put it inside the raised part)."""

    kind = "surface_step"
    on_described_robots = False
    example: ClassVar[dict[str, Any]] = {"edge_axis": "y", "edge_m": 1.5, "height_m": 0.003}
    replaces_surface = True
    summary = "a height step in the surface that the tip must cross"
    edge_axis: str = _AXIS
    edge_m: float = param(unit="m", doc="where the edge lies along edge_axis", minimum=-1e3, maximum=1e3)
    height_m: float = param(unit="m", doc="the step: > 0 up, < 0 down", minimum=-0.05, maximum=0.05)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.height_m == 0.0:
            raise InvalidParameterError("height_m", self.height_m, "must not be 0 (m)")

    def edit_spec(self, spec: Any, tag: str) -> None:
        geometry.add_surface_tiles(spec, tag, edge_axis=self.edge_axis, edge_m=self.edge_m, height_m=self.height_m)

    def begin(self, st: FaultState, plant: Any) -> None:
        plant.use_surface(st.tag)

    def finish(self, st: FaultState, plant: Any) -> None:
        plant.use_surface(None)


@dataclass(frozen=True, kw_only=True)
class SurfaceGap(PlantFault):
    """A gap of ``width_m`` in the surface beyond an edge: the tip dips into it (a sphere of radius rho sinks
    rho - sqrt(rho^2 - (w/2)^2) into a gap of width w < 2 rho) and loses contact if it is wider."""

    kind = "surface_gap"
    on_described_robots = False
    example: ClassVar[dict[str, Any]] = {"edge_axis": "y", "edge_m": 1.5, "width_m": 0.02}
    replaces_surface = True
    summary = "a gap in the surface that the tip must cross"
    edge_axis: str = _AXIS
    edge_m: float = param(unit="m", doc="where the gap begins along edge_axis", minimum=-1e3, maximum=1e3)
    width_m: float = param(unit="m", doc="the gap's width", minimum=0.0, maximum=1.0, strict=True)

    def edit_spec(self, spec: Any, tag: str) -> None:
        geometry.add_surface_tiles(spec, tag, edge_axis=self.edge_axis, edge_m=self.edge_m, gap_m=self.width_m)

    def begin(self, st: FaultState, plant: Any) -> None:
        plant.use_surface(st.tag)

    def finish(self, st: FaultState, plant: Any) -> None:
        plant.use_surface(None)


@dataclass(frozen=True, kw_only=True)
class PayloadDrop(PlantFault):
    """The payload on link 2 (on a described robot: at its tip) falls off (its mass becomes ``remaining_kg`` at one
    step); the nominal model keeps whatever payload it was told of. The scenario's plant must carry more than
    ``remaining_kg`` at start_s."""

    kind = "payload_drop"
    example: ClassVar[dict[str, Any]] = {"remaining_kg": 0.0}
    summary = "the payload on link 2 falls off (mass change at one step)"
    one_step = True
    needs_mujoco = False  # set_payload_mass: every plant has it
    remaining_kg: float = param(0.0, unit="kg", doc="the payload's mass after the drop", minimum=0.0, maximum=1e3)

    def begin(self, st: FaultState, plant: Any) -> None:
        plant.set_payload_mass(self.remaining_kg)

    def check_scenario(self, scenario: Any) -> tuple[str, str] | None:
        carried = scenario.plant.payload_kg
        for s in sorted(scenario.plant.payload_steps, key=lambda s: s.time_s):
            if s.time_s <= self.start_s:
                carried = s.mass_kg
        if not carried > self.remaining_kg:
            return "remaining_kg", (
                f"the plant carries {carried:g} kg at start_s = {self.start_s:g} s ([plant] payload_kg, "
                f"payload_steps): nothing to drop to {self.remaining_kg:g} kg"
            )
        return None
