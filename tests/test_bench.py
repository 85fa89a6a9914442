"""``mobman bench --quick`` runs and prints every row the benchmark promises (no timed assertions)."""

from __future__ import annotations

from mobman_mj import controllers
from mobman_mj.cli import main


def test_bench_quick_prints_every_row(capsys):
    assert main(["bench", "--quick"]) == 0
    out = capsys.readouterr().out
    for row in ("raw mj_step", "Plant.measure", "Reduction.evaluate", "recording", "memory (peak RSS"):
        assert row in out, row
    for name in controllers.CONTROLLERS:
        assert f"{name}.compute" in out, name
        assert any(line.split()[:1] == [name] and "x" in line for line in out.splitlines()), name
    for target in ("target <= 3", "target <= 1.25", "target <= 1.2)"):
        assert target in out, target
