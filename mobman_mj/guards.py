"""The run's guards and events: saturation periods, tip-contact losses, wheel lifts (plain Python, no MuJoCo).

``Guards.update`` takes one step's flags (``F_CLIPPED``, ``F_NO_CONTACT``, ``F_WHEEL_OFF``) and returns the
events that step starts or ends, and the reason to abort (a contact lost for longer than the timeout), if any.
``quiet`` says whether a step without flags can skip ``update`` (nothing is open that could end).
"""

from __future__ import annotations

from dataclasses import dataclass

#: flags of one step
F_CLIPPED, F_NO_CONTACT, F_WHEEL_OFF = 1, 2, 4


@dataclass(frozen=True)
class Event:
    """Something that happened during a run: ``kind`` in EVENT_KINDS, at time ``t`` (s) and step."""

    t: float
    step: int
    kind: str
    message: str


EVENT_KINDS = (
    "contact_lost", "contact_regained", "saturation_start", "saturation_end", "wheel_lift", "payload_change", "abort",
    "mujoco_warning", "interrupt", "fault_start", "fault_end", "warning",
)  # fmt: skip


class Guards:
    """Hysteresis and timeouts over the step flags.

    lost_contact_timeout_s: a tip contact lost for longer than this aborts the run (s).
    saturation_hold_s: a saturation period ends once no torque has been clipped for this long (s).
    """

    def __init__(self, *, lost_contact_timeout_s: float, saturation_hold_s: float):
        self.lost_contact_timeout_s = lost_contact_timeout_s
        self.saturation_hold_s = saturation_hold_s
        self.lost_since: float | None = None
        self.saturating = False
        self.sat_since = self.last_clip = 0.0
        self.wheel_lifted = False

    @property
    def quiet(self) -> bool:
        """Nothing open: a step without flags changes nothing."""
        return not self.saturating and self.lost_since is None

    def update(self, t: float, k: int, flags: int, wheel_normal=None) -> tuple[list[Event], str | None]:
        """Events of step ``k`` at time ``t`` (s) with ``flags``, and an abort reason or None.
        ``wheel_normal``: the floor forces [wheel_R, wheel_L, ...] (N), to name a lifted wheel."""
        events: list[Event] = []
        if flags & F_CLIPPED:
            if not self.saturating:
                self.saturating, self.sat_since = True, t
                events.append(Event(t, k, "saturation_start", "torque clipped to the actuator range"))
            self.last_clip = t
        elif self.saturating and t - self.last_clip >= self.saturation_hold_s:
            self.saturating = False
            held = self.last_clip - self.sat_since
            events.append(Event(t, k, "saturation_end", f"torques within range again after {held:.3f} s"))
        if flags & F_NO_CONTACT:
            if self.lost_since is None:
                self.lost_since = t
                events.append(Event(t, k, "contact_lost", "the tip left the surface"))
            elif t - self.lost_since > self.lost_contact_timeout_s:
                return events, f"contact lost for {t - self.lost_since:.3f} s (since t = {self.lost_since:.3f} s)"
        elif self.lost_since is not None:
            events.append(Event(t, k, "contact_regained", f"after {t - self.lost_since:.3f} s"))
            self.lost_since = None
        if not self.wheel_lifted and flags & F_WHEEL_OFF:
            # a driven wheel off the floor (the passive casters may unload; their forces are in the rows)
            self.wheel_lifted = True
            off = ["wheel_R", "wheel_L"] if wheel_normal is None else [
                n for n, f in zip(("wheel_R", "wheel_L"), wheel_normal[:2], strict=True) if f <= 0.0
            ]  # fmt: skip
            events.append(Event(t, k, "wheel_lift", f"no floor contact on {', '.join(off)}"))
        return events, None
