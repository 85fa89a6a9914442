"""The tables that print per-coordinate metrics (the comparison and difference tables, the one-line summary, the
sweep's summary) take the robot's coordinate names: from the metrics themselves, or from its dims."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mobman_mj import chunks
from mobman_mj.commands import _summary
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.metrics import MetricsSink
from mobman_mj.runner import comparison_table, difference_table
from mobman_mj.sweep import report, spec

SEVEN = Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x")
ROBOTS = pytest.mark.parametrize("dims", [TWO_LINK, SEVEN], ids=["two_link", "seven"])


def _metrics(dims: Dims, offset: float = 0.0) -> dict:
    """The numeric sections of a run's metrics (a MetricsSink over synthetic rows), with the run's status,
    reason, length and timing."""
    n = 500
    rng = np.random.default_rng(0)
    rows = chunks.allocate(n, dims.nq, 0, dims)
    rows["t"][:] = np.arange(n) * 1e-3
    rows["zeta"][:] = offset + 0.1 * rng.normal(size=rows["zeta"].shape)
    rows["tau"][:] = rng.normal(size=rows["tau"].shape)
    rows["e_lambda"][:] = 0.5
    rows["in_contact"][:] = True
    sink = MetricsSink(tail_start_s=0.25, settle_band=(0.02,) * dims.nz, dims=dims)
    sink.begin(dt=1e-3, total_steps=n)
    sink.write(rows, 0)
    return {
        "status": "completed", "reason": "", **sink.result(), "run": {"simulated_s": 0.5},
        "timing": {"real_time_factor": 2.0},
    }  # fmt: skip


def _result(dims: Dims, controller: str = "pd", offset: float = 0.0) -> SimpleNamespace:
    sc = SimpleNamespace(name="synthetic", description="rows by hand", tail_start=0.25, duration_s=0.5)
    return SimpleNamespace(controller=controller, scenario=sc, metrics=_metrics(dims, offset))


@ROBOTS
def test_the_comparison_table_has_a_column_per_coordinate_of_the_robot(dims):
    text = comparison_table([_result(dims), _result(dims, "model_based")])
    lines = text.splitlines()
    head = next(line for line in lines if line.startswith("| controller"))
    assert head.startswith(
        "| controller | status | " + " | ".join(f"tail RMS {z}" for z in dims.zeta_names) + " | "
        + " | ".join(f"tail max {z}" for z in dims.zeta_names) + " | force tail mean err (N) |"
    )  # fmt: skip
    row = next(line for line in lines if line.startswith("| pd |"))
    assert len(row.split(" | ")) == len(head.split(" | "))
    units = "y in m, theta and theta1 in rad" if dims == TWO_LINK else "x in m, theta, arm_1, arm_2, arm_3, " \
        "arm_5, arm_6 and arm_7 in rad"  # fmt: skip
    assert f"Tail: t >= 0.25 s of 0.5 s. Units: {units}." in lines


@ROBOTS
def test_the_difference_table_and_the_summary_line_name_the_robots_coordinates(dims):
    text = difference_table([_result(dims, offset=1.0)], [_result(dims)])
    head = next(line for line in text.splitlines() if line.startswith("| controller"))
    assert " | ".join(f"d tail RMS {z}" for z in dims.zeta_names) in head
    row = next(line for line in text.splitlines() if line.startswith("| pd |"))
    assert len(row.split(" | ")) == len(head.split(" | "))
    line = _summary(_result(dims))
    assert line.startswith("pd: completed; tail RMS " + dims.zeta_names[0] + " ")
    assert all(f" {z} " in line for z in dims.zeta_names) and "arm_4" not in line


def test_the_two_link_tables_read_as_before():
    head = comparison_table([_result(TWO_LINK)]).splitlines()[4]
    assert head.startswith(
        "| controller | status | tail RMS y | tail RMS theta | tail RMS theta1 | tail max y | tail max theta | "
        "tail max theta1 | force tail mean err (N) |"
    )
    assert report.key_metrics(TWO_LINK) == (
        ("tracking.tail_rms.y", "tail RMS y (m)"), ("tracking.tail_rms.theta", "tail RMS theta (rad)"),
        ("tracking.tail_rms.theta1", "tail RMS theta1 (rad)"), ("force.tail_rms_error", "force tail RMS error (N)"),
    )  # fmt: skip


TINY = """
name = "tiny"
scenario = "paper"
controllers = ["pd"]
[set]
duration_s = 0.3
[grid]
"nominal.scale" = [0.7, 1.0]
"initial.theta" = [0.785, 1.29]
"""


@ROBOTS
def test_the_sweep_summary_and_figures_take_the_robots_coordinates(dims, tmp_path: Path):
    (tmp_path / "sweep.toml").write_text(TINY)
    sweep = spec.load(tmp_path / "sweep.toml")
    assert report.key_metrics(dims)[:-1] == tuple(
        (f"tracking.tail_rms.{z}", f"tail RMS {z} ({u})") for z, u in zip(dims.zeta_names, dims.zeta_units, strict=True)
    )
    rows = [
        {"run_id": r.run_id, "controller": r.controller, "plant": "mujoco", "seed": 0, **r.swept,
         "status": "completed", "reason": "", "run.simulated_s": 0.3, "force.tail_rms_error": 1.0,
         **{f"tracking.tail_rms.{z}": 0.1 * (k + 1) for k, z in enumerate(dims.zeta_names)}}
        for r in sweep.runs
    ]  # fmt: skip
    text = report.summary(sweep, rows, dims=dims)
    head = next(line for line in text.splitlines() if line.startswith("| controller"))
    for z in dims.zeta_names:
        assert f"| {z} median | {z} p90 | {z} max |" in head
    row = next(line for line in text.splitlines() if line.startswith("| pd |"))
    assert len(row.split(" | ")) == len(head.split(" | "))
    last = dims.zeta_names[-1]
    assert f"{0.1 * dims.nz:.3g} | {0.1 * dims.nz:.3g} | {0.1 * dims.nz:.3g} | 1 | 1 | 1 |" in row, (last, row)
    names = report.figure_names(sweep, dims=dims)
    assert f"heatmap_tracking.tail_rms.{last}.png" in names and len(names) == 1 + dims.nz + 1
