"""The guards' hysteresis and timeouts, and the chunk buffer, as plain objects (no simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from mobman_mj.chunks import COLUMN_NAMES, ChunkBuffer, layout, row_size
from mobman_mj.dims import TWO_LINK
from mobman_mj.guards import F_CLIPPED, F_NO_CONTACT, F_WHEEL_OFF, Guards

DT = 0.001


def _run(guards: Guards, flags_at) -> tuple[list, str | None, int]:
    """Feed ``flags_at(k)`` for 1000 steps; the events, the abort reason and the step it came at."""
    events = []
    for k in range(1000):
        evs, why = guards.update(k * DT, k, flags_at(k), np.array([1.0, 0.0]))
        events += evs
        if why:
            return events, why, k
    return events, None, -1


def test_a_saturation_period_ends_after_the_hold_time():
    g = Guards(lost_contact_timeout_s=0.05, saturation_hold_s=0.1)
    events, why, _ = _run(g, lambda k: F_CLIPPED if 10 <= k < 20 else 0)
    assert why is None
    assert [(e.kind, e.step) for e in events] == [("saturation_start", 10), ("saturation_end", 119)]
    assert g.quiet


def test_a_clip_within_the_hold_time_keeps_the_period_open():
    g = Guards(lost_contact_timeout_s=0.05, saturation_hold_s=0.1)
    events, _, _ = _run(g, lambda k: F_CLIPPED if k in (10, 60) else 0)
    assert [(e.kind, e.step) for e in events] == [("saturation_start", 10), ("saturation_end", 160)]


def test_a_contact_lost_beyond_the_timeout_aborts():
    g = Guards(lost_contact_timeout_s=0.05, saturation_hold_s=0.1)
    events, why, k = _run(g, lambda k: F_NO_CONTACT if k >= 100 else 0)
    assert [e.kind for e in events] == ["contact_lost"] and k == 151
    assert "contact lost for 0.051 s (since t = 0.100 s)" in why


def test_a_short_contact_loss_is_regained():
    g = Guards(lost_contact_timeout_s=0.05, saturation_hold_s=0.1)
    events, why, _ = _run(g, lambda k: F_NO_CONTACT if 100 <= k < 120 else 0)
    assert why is None and [(e.kind, e.step) for e in events] == [("contact_lost", 100), ("contact_regained", 120)]


def test_a_wheel_lift_is_reported_once_naming_the_wheel():
    g = Guards(lost_contact_timeout_s=0.05, saturation_hold_s=0.1)
    events, _, _ = _run(g, lambda k: F_WHEEL_OFF if k % 7 == 0 else 0)
    assert [e.kind for e in events] == ["wheel_lift"] and events[0].message == "no floor contact on wheel_L"


class _Sink:
    def __init__(self, fail: bool = False):
        self.rows, self.starts, self.ended, self.fail = [], [], None, fail

    def begin(self, *, dt, total_steps):
        pass

    def write(self, rows, start):
        self.rows.append({k: v.copy() for k, v in rows.items()})
        self.starts.append(start)

    def event(self, event):
        pass

    def end(self, *, status, reason):
        self.ended = status
        if self.fail:
            raise RuntimeError("sink failed")


@pytest.mark.parametrize("rows", [1, 3, 7, 10])
def test_chunks_hand_every_row_to_every_sink_once(rows):
    nq = 2
    a, b = _Sink(), _Sink()
    buf = ChunkBuffer(nq=nq, rows=rows, sinks=(a, b), total_steps=10, dims=TWO_LINK)
    lay = layout(nq, 0, TWO_LINK)
    for k in range(10):
        buf.F[buf.j, lay["t"][0]] = k
        buf.F[buf.j, lay["saturated"][0]] = k % 2
        buf.F[buf.j, lay["qpos"][0] + 1] = -k
        buf.advance()
    buf.end("completed", "")
    for s in (a, b):
        t = np.concatenate([r["t"] for r in s.rows])
        np.testing.assert_array_equal(t, np.arange(10.0))
        assert s.starts == list(range(0, 10, rows))
        sat = np.concatenate([r["saturated"] for r in s.rows])
        assert sat.dtype == bool and sat.tolist() == [bool(k % 2) for k in range(10)]
        np.testing.assert_array_equal(np.concatenate([r["qpos"] for r in s.rows])[:, 1], -np.arange(10.0))
        assert set(s.rows[0]) == {*COLUMN_NAMES, "qpos", "reports"} and s.ended == "completed"
    assert buf.F.shape[1] == row_size(nq, 0, TWO_LINK)


def test_every_sink_ends_even_when_one_raises():
    a, b = _Sink(fail=True), _Sink()
    buf = ChunkBuffer(nq=1, rows=4, sinks=(a, b), total_steps=4, dims=TWO_LINK)
    with pytest.raises(RuntimeError, match="sink failed"):
        buf.end("aborted", "x")
    assert a.ended == b.ended == "aborted"
