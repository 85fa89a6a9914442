"""The faults of one run, as the loop meets them: their windows in plant steps, their states, and three hooks.

Per step the loop calls, in the order of the data flow (``loop.run``)::

    events = schedule.world(t, k)        # before the measurement: starts and ends (fault_start / fault_end
                                         # events), then every active plant fault acts on the world
    why = schedule.sense(t, seen)        # after the sensors: the sensor faults edit what the controller sees;
                                         # a reason to abort if that is non-finite and the law does not say it
                                         # handles non-finite input (Controller.handles_nonfinite)
    tau_plant = schedule.actuate(t, tau) # after controller.compute: what the plant receives (a copy; tau stays
                                         # the command); schedule.limited says whether a fault cut a torque

and ``close()`` once at the end: the faults still active finish (the plant's friction, surface and pushes are
restored; a dropped payload stays dropped, as a payload step does). Several faults of a category act in the order
of the scenario's list.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mobman_mj.faults.base import ACTUATOR, PLANT, SENSOR, Fault, FaultState
from mobman_mj.guards import Event


class FaultSchedule:
    """The run-time side of ``faults`` on ``plant`` at timestep ``dt`` (s); ``actuators``: the robot's motors in the
    order of tau (``dims.Dims.tau_names``, what an actuator fault names); ``seed``: the run's seed (each fault's
    generator is seeded from it and the fault's index); ``law``: the controller, for ``handles_nonfinite`` and
    its name in an abort reason."""

    def __init__(
        self, faults: Sequence[Fault], *, plant: Any, dt: float, actuators: Sequence[str], seed: int = 0,
        law: Any = None,
    ):  # fmt: skip
        self.plant = plant
        self.faults = tuple(faults)
        self.states = [FaultState(i, dt, seed, tuple(actuators)) for i in range(len(self.faults))]
        self.windows = [f.window_steps(dt) for f in self.faults]
        self.handles_nonfinite = bool(getattr(law, "handles_nonfinite", False))
        self.law_name = getattr(law, "name", "the law")
        #: whether any fault edits what the controller sees (the loop then never reads the true measurement)
        self.senses = any(f.category == SENSOR for f in self.faults)
        self.active = [False] * len(self.faults)
        self.limited = False
        self._acting: dict[str, list[int]] = {ACTUATOR: [], SENSOR: [], PLANT: []}
        self._every = [i for i, f in enumerate(self.faults) if f.category == SENSOR and getattr(f, "every_step", False)]
        self._sensing = sorted(self._every)
        self._tau = np.zeros(len(actuators))
        steps = {s for w in self.windows for s in w if s is not None}
        self._changes = sorted(steps)
        self._next = self._changes[0] if self._changes else math.inf

    # --- the hooks --------------------------------------------------------------------------------------------
    def world(self, t: float, k: int) -> list[Event]:
        """Step ``k`` at ``t`` (s): the faults that end or start now (their events), then the plant faults act."""
        events: list[Event] = []
        if k >= self._next:
            events = self._switch(t, k)
        plant = self.plant
        for i in self._acting[PLANT]:
            self.faults[i].act(self.states[i], t, plant)
        return events

    def sense(self, t: float, seen: Any) -> str | None:
        """Edit the sensed measurement ``seen`` (q, qd, lambda_h) in place; a reason to abort, or None."""
        if not self._sensing:
            return None
        for i in self._sensing:
            self.faults[i].sense(self.states[i], t, seen, self.active[i])
        if self.handles_nonfinite or not self._acting[SENSOR]:
            return None
        if math.isfinite(seen.lambda_h) and np.isfinite(seen.q).all() and np.isfinite(seen.qd).all():
            return None
        what = [n for n, ok in (("lambda_h", math.isfinite(seen.lambda_h)), ("q", np.isfinite(seen.q).all()),
                                ("qd", np.isfinite(seen.qd).all())) if not ok]  # fmt: skip
        who = ", ".join(f"faults[{i}] {self.faults[i].kind}" for i in self._acting[SENSOR])
        return (
            f"{who} made the sensed {', '.join(what)} non-finite at t = {t:.4f} s, and {self.law_name} does not "
            "declare that it handles non-finite input (Controller.handles_nonfinite)"
        )

    def actuate(self, t: float, tau: np.ndarray) -> np.ndarray:
        """The torques (2 + n,) N m the plant receives: ``tau`` itself when no actuator fault acts, else a copy the
        active ones edited (``limited``: whether one cut a torque)."""
        acting = self._acting[ACTUATOR]
        if not acting:
            self.limited = False
            return tau
        out = self._tau
        out[:] = tau
        limited = False
        for i in acting:
            limited |= bool(self.faults[i].actuate(self.states[i], t, out))
        self.limited = limited
        return out

    def close(self) -> None:
        """The end of the run: every fault still active finishes (no event)."""
        for i, on in enumerate(self.active):
            if on:
                self._stop(i)

    # --- starts and ends ---------------------------------------------------------------------------------------
    def _switch(self, t: float, k: int) -> list[Event]:
        events = []
        for i, (_, stop) in enumerate(self.windows):
            if stop == k and self.active[i]:
                self._stop(i)
                events.append(Event(t, k, "fault_end", f"faults[{i}] {self.faults[i].kind} ended"))
        for i, (first, _) in enumerate(self.windows):
            if first == k:
                f, st = self.faults[i], self.states[i]
                st.start_t = t
                f.begin(st, self.plant)
                self.active[i] = True
                self._acting[f.category].append(i)
                self._acting[f.category].sort()
                if f.category == SENSOR and i not in self._sensing:
                    self._sensing = sorted({*self._sensing, i})
                what = f.describe_instance()
                events.append(Event(t, k, "fault_start", f"faults[{i}] {f.kind}" + (f": {what}" if what else "")))
        later = [s for s in self._changes if s > k]
        self._next = later[0] if later else math.inf
        return events

    def _stop(self, i: int) -> None:
        f = self.faults[i]
        f.finish(self.states[i], self.plant)
        self.active[i] = False
        self._acting[f.category].remove(i)
        if i not in self._every and i in self._sensing:
            self._sensing.remove(i)
