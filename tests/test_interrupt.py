"""Interruptions: SIGINT and SIGTERM end a run at its next step, with every output written.

The subprocess tests interrupt a real `mobman run` mid-run, as Ctrl-C or a job scheduler would: exit
status 130 or 143, no traceback, metrics.json with status "interrupted" and the signal in its reason, the
figures of what ran, and a recording closed with its footer (the lazy reader needs the footer's manifest).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from rerun.chunk import RrdReader

from mobman_mj import scenario as scn
from mobman_mj.figures import FIGURE_NAMES
from mobman_mj.loop import run
from mobman_mj.runner import build, compare
from mobman_mj.stop import StopRequest, stop_on_signals


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_run_ends_it_with_every_output(tmp_path, sig, status):
    out = tmp_path / "run"
    rrd = out / "recording.rrd"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mobman_mj.cli", "run", "paper", "--duration", "120", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # mid-run: the recorder sends its rows every 10000 steps (about 3.7 MB), after the scene (0.1 MB)
        size, deadline = 0, time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and size < 1_000_000:
            size = rrd.stat().st_size if rrd.exists() else 0
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        assert size >= 1_000_000, "the run did not get going"
        proc.send_signal(sig)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status, stderr
    assert "Traceback" not in stderr and f"interrupted by {sig.name}" in stderr, stderr
    assert "INTERRUPTED at" in stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "interrupted" and m["reason"] == f"interrupted by {sig.name}"
    assert 10_000 <= m["run"]["steps"] < 120_000 and m["events"]["interrupt"] == 1
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(FIGURE_NAMES)
    assert not (out / ".mobman.lock").exists()
    store = RrdReader(rrd).store()  # raises on a file without its footer
    assert store.summary()


class _StopAfter:
    """A stop request that turns true at its ``n + 1``-th read (the loop reads it once per step)."""

    reason = "test stop"

    def __init__(self, n: int):
        self.reads, self.n = 0, n

    @property
    def requested(self) -> bool:
        self.reads += 1
        return self.reads > self.n


def test_the_loop_stops_at_the_next_step():
    sc = scn.resolve("paper")
    setup = build(sc)
    tr = run(
        plant=setup.plant, reduction=setup.reduction, controller=scn.make_controller(sc, "model_based"),
        reference=sc.reference.build(), q0=setup.q0, duration_s=1.0, stop=_StopAfter(123), chunk_rows=50,
    )  # fmt: skip
    assert (tr.status, tr.reason, tr.steps) == ("interrupted", "test stop", 123)
    assert [e.kind for e in tr.events][-1] == "interrupt"


def test_an_interrupted_comparison_skips_the_rest_and_writes_what_ran(tmp_path):
    res = compare(
        scn.resolve("paper"), ["model_based", "robust"], out_dir=tmp_path, duration_s=0.3, record=False,
        stop=_StopAfter(100),  # read before each run, then once per step
    )  # fmt: skip
    assert [(r.controller, r.metrics["status"]) for r in res] == [("model_based", "interrupted")]
    steps = res[0].traj.steps
    assert 90 < steps < 100  # of 300
    table = (tmp_path / "comparison.md").read_text()
    assert f"| model_based | interrupted at {steps * 1e-3:.2f} s |" in table and "robust" not in table.split("|---")[1]
    assert not (tmp_path / "robust").exists()


def test_signal_handlers_are_restored_and_a_second_signal_raises():
    before = signal.getsignal(signal.SIGTERM)
    stop = StopRequest()
    with stop_on_signals(stop):
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested and stop.reason == "interrupted by SIGTERM" and stop.exit_status == 143
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) is before
