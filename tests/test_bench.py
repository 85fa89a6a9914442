"""``mobman bench --quick`` runs and prints every row the benchmark promises (no timed assertions); ``mobman warmup``
fills numba's cache."""

from __future__ import annotations

import re

import pytest

from mobman_mj import bench, controllers
from mobman_mj import scenario as scn
from mobman_mj.bench import _PART_LABELS, startup_parts
from mobman_mj.cli import main

# the benchmark itself: fresh processes, a cold numba cache, memory runs (the largest part of the fast suite's time,
# measured with --durations): in `make test`, not in `make test-fast`
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def quick_out():
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["bench", "--quick"]) == 0
    return buf.getvalue()


def test_bench_quick_prints_every_row(quick_out):
    out = quick_out
    for row in ("raw mj_step", "Plant.measure", "Reduction.evaluate", "recording", "memory (peak RSS"):
        assert row in out, row
    for name in controllers.CONTROLLERS:
        assert f"{name}.compute" in out, name
        assert any(line.split()[:1] == [name] and "x" in line for line in out.splitlines()), name
    for target in ("target <= 1.25", "target <= 1.2)"):
        assert target in out, target
    for name in controllers.CONTROLLERS:  # issue 23: every built-in law's paired ratio against its target
        assert re.search(rf"closed loop {name} / mj_step \(paired\) = \d+\.\d+  \(target <= 2\.3, ceiling 2\.6\)", out)
    assert re.search(r"TIAGo \(tiago_table, adaptive_robust_plus\) closed loop / its mj_step \(paired\) = "
                     r"\d+\.\d+  \(target <= 3\): (ok|MISSED)", out)  # fmt: skip
    assert re.search(r"TIAGo's rest = -?\d+\.\d+ us, the 2-link robot's \(adaptive_robust_plus\) -?\d+\.\d+ us  "
                     r"\(target: no larger\): (ok|MISSED)", out)  # fmt: skip


def test_bench_quick_prints_start_up_and_user_memory(quick_out):
    out = quick_out
    number = r"\s+(\d+\.\d+)"
    for cmd in ("run paper --duration 0.1 --no-record --quiet --no-figures ", "run paper --duration 0.1 --no-record"):
        # warm wall and CPU; --quick leaves the cold columns out (nan)
        assert re.search(re.escape(cmd) + r".*" + number * 2 + r"\s+nan\s+nan\s+s$", out, re.M), cmd
    for label in _PART_LABELS.values():  # every part, warm and cold
        assert re.search(re.escape(label) + number * 2, out), label
    assert "memory on the user's path" in out and "MB per simulated s" in out and "--scene-every 100" in out
    for target in ("warm start without figures", "the six figures", "memory on the user's path 2 s / 0.5 s"):
        assert re.search(re.escape(target) + r".*\(target <= (0\.8|1(\.2)?)( s)?\): (ok|MISSED)", out), target
    assert "the first run's real-time factor without its compile: not measured (--quick)" in out


def test_startup_parts_add_up_to_the_process():
    """The parts, each measured on its own, add up to the start's wall time (only the gaps between them missing)."""
    p = startup_parts(cold=False, duration_s=0.02)
    parts = [k for k in _PART_LABELS if k not in ("total", "numba import")]
    assert sum(p[k] for k in parts) == pytest.approx(p["total"], rel=0.02)
    assert all(p[k] >= 0 for k in parts if k != "kernels")  # kernels is a difference of two loops


def test_user_memory_run_writes_the_outputs(quick_out):
    """The user's-path memory runs (fresh processes of ``mobman run``, recording and figures on) completed and wrote
    their six figures and a recording."""
    runs = re.findall(
        r"^  (\d+(?:\.\d+)?) s: peak \d+\.\d MiB, recording (\d+\.\d) MB, (\d+) figures, (\w+) ", quick_out, re.M
    )
    assert [r[0] for r in runs] == ["0.5", "2"], runs
    assert all(float(mb) > 0 and figures == "6" and status == "completed" for _, mb, figures, status in runs), runs


def test_warmup_runs_every_scenario_and_law(capsys):
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    for name in scn.shipped():
        for law in controllers.CONTROLLERS:
            assert f"  {name} / {law}: " in out
    assert f"kernels of {len(scn.shipped()) * len(controllers.CONTROLLERS)} runs" in out


def test_scene_every_makes_a_smaller_recording(quick_out):
    """--scene-every N (the option for long runs) thins the 3D scene: a smaller file for the same run (the bench's
    own pair of fresh 0.5 s runs, their sizes printed to the kB)."""
    m = re.search(r"with --scene-every 100 .*: the 0\.5 s recording (\d+\.\d{3}) MB against (\d+\.\d{3}) MB", quick_out)
    assert m is not None
    sparse, dense = float(m.group(1)), float(m.group(2))
    assert 0 < sparse < dense, (sparse, dense)


@pytest.mark.parametrize("section", bench.SECTIONS)
def test_only_runs_the_sections_asked(section, monkeypatch, capsys):
    """``--only S`` calls S's measurement and no other's (each section's function replaced by a recorder: what runs
    inside them is the quick fixture's), and prints S's target lines."""
    called = []

    def loop(*args):
        called.append("loop")
        return ["  closed loop ok"]

    def start(repeat, cold_commands=True):
        called.append("start-up")
        return {"no_figures_cmd": "cmd", "no_figures_warm": 0.5, "no_figures_warm_cpu": 0.5, "first_run": None,
                "warm": {"figures": 0.5, "figures cpu": 0.5}}  # fmt: skip

    def user(short_s, long_s):
        called.append("user-memory")
        return {"ratio": 1.0}

    monkeypatch.setattr(bench, "_loop_sections", loop)
    monkeypatch.setattr(bench, "startup", start)
    monkeypatch.setattr(bench, "user_path_memory", user)
    assert main(["bench", "--quick", "--only", section]) == 0
    out = capsys.readouterr().out
    assert called == [section]
    expected = {"loop": "closed loop ok", "start-up": "warm start without figures (cmd) = 0.50 s",
                "user-memory": "memory on the user's path 2 s / 0.5 s = 1.000"}  # fmt: skip
    for name, text in expected.items():
        assert (text in out) == (name == section), (name, out)
