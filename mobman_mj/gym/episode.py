"""One episode: a run of a scenario built as ``runner.run_scenario`` builds it, driven by the environment.

``Episode`` takes what ``run_scenario`` takes (the resolved scenario, the law, the seed, an output folder) and
builds the same run from the same public pieces: ``runner.build`` (on compiled models from a
``sweep.reuse.BuildCache``, rewound), ``scenario.make_controller``, the metrics sinks (``metrics.MetricsSink``,
``faults.FaultMetrics``), with an output folder the recorder and the figures, and ``stepper.ClosedLoop`` with
``run_scenario``'s arguments. Its ``metrics()`` is ``runner.metrics_document``, the dict metrics.json holds; so
an episode whose residual is zero at every step gives the tracking and force sections of ``mobman run`` bit for
bit (tests/test_gym.py).

``law=None`` is direct torque: ``DirectTorque``, a law whose torque is zero, so that the action is all of it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from pathlib import Path
from typing import Any

import numpy as np

from mobman_mj import faults, provenance, runner
from mobman_mj import scenario as scn
from mobman_mj.controllers.base import ControlInput, Controller
from mobman_mj.metrics import MetricsSink
from mobman_mj.outputs import OutputFolder
from mobman_mj.scenario import Scenario
from mobman_mj.stepper import ClosedLoop
from mobman_mj.sweep.reuse import BuildCache

__all__ = ["DirectTorque", "Episode"]


class DirectTorque(Controller):
    """No law: tau = 0 (ntau,) N m at every control step, so that a residual is the whole command."""

    name = "direct_torque"
    summary = "no law: the environment's action is the torque"

    def law(self, inp: ControlInput) -> tuple[np.ndarray, float]:  # pragma: no cover - compute returns first
        return np.zeros(self.dims.nz), 0.0

    def compute(self, inp: ControlInput) -> np.ndarray:
        self.tau[:] = 0.0
        return self.tau


class Episode:
    """One run of ``scenario`` (resolved: engine, duration and randomised keys applied) with the law ``law`` (a
    name, ``module:Name``, ``file.py:Name``, or None: ``DirectTorque``) and sensor-noise ``seed``.

    out_dir: write the run's usual outputs there (scenario.toml, metrics.json, recording.rrd, figures/*.png),
    held as ``run_scenario`` holds its folder (``outputs.OutputFolder``); None: none. shortened: the duration was
    changed from the scenario file's (a fault after the end is then a warning, as for ``mobman run
    --duration``). cache: the compiled plants and models to reuse (``sweep.reuse.BuildCache``); call: the
    provenance's call text.

    ``loop`` is the ``ClosedLoop`` (reset here); ``close()`` ends it and writes the outputs; ``metrics()`` the
    document once closed."""

    def __init__(self, scenario: Scenario, law: str | None, *, seed: int, out_dir: Path | None, shortened: bool,
                 cache: BuildCache, call: str):  # fmt: skip
        self.scenario, self.seed, self.out_dir = scenario, seed, out_dir
        warnings = runner.run_warnings(scenario, shortened=shortened)
        resolved = scn.with_absolute_paths(dataclasses.replace(scenario, seed=seed))
        self.scenario_toml = scn.dumps(resolved)
        self._stack = contextlib.ExitStack()
        try:
            self._build(law, cache, call, warnings)
        except BaseException:
            self._stack.close()
            raise
        self._metrics: dict[str, Any] | None = None

    def _build(self, law: str | None, cache: BuildCache, call: str, warnings: list[str]) -> None:
        sc, seed, out_dir = self.scenario, self.seed, self.out_dir
        cls = DirectTorque if law is None else scn.law_of(sc, law)
        prov = provenance.gather(
            scenario_text=self.scenario_toml, scenario_file=provenance.SCENARIO_FILE if out_dir else None,
            source=sc.source, spec=law or DirectTorque.name, law=cls, seed=seed, call=call,
        )  # fmt: skip
        models = self._stack.enter_context(cache.checkout(sc))
        setup = runner.build(sc, models=models)
        dims = setup.reduction.dims
        start_inertia = functools.partial(setup.reduction.inertia_diagonal, setup.q0)  # (scale_by_inertia gains)
        ctrl = DirectTorque(dims=dims) if law is None else scn.make_controller(sc, law, dims, inertia=start_inertia)
        self.controller, self.prov, self.setup = ctrl.name, prov, setup
        self.sink = MetricsSink(tail_start_s=sc.tail_start, settle_band=sc.settle_band, dims=dims)
        self.fault_sink = faults.FaultMetrics(sc.faults, settle_band=sc.settle_band, dims=dims)
        sinks: list[Any] = [self.sink, self.fault_sink]
        self.fig_sink = None
        if out_dir is not None:
            from mobman_mj.figures import FigureSink
            from mobman_mj.recording import POSE_EVERY, Recorder

            self._stack.enter_context(OutputFolder(out_dir, runner.run_outputs()))
            runner.write_text(out_dir / provenance.SCENARIO_FILE, self.scenario_toml)
            rec = Recorder(
                out_dir / "recording.rrd", plant=setup.plant, title=f"{sc.name}: {ctrl.name}", pose_every=POSE_EVERY,
                reports=ctrl.reports, dims=dims, properties=provenance.recording_properties(prov),
            )  # fmt: skip
            self.fig_sink = FigureSink(dims=dims)
            sinks += [rec, self.fig_sink]
        self.loop = ClosedLoop(
            plant=setup.plant, reduction=setup.reduction, controller=ctrl, reference=sc.reference.build(),
            q0=setup.q0, duration_s=sc.duration_s, disturbance=sc.disturbance.build(), sensors=sc.sensors.build(),
            seed=seed, decimation=sc.decimation, lost_contact_timeout_s=sc.lost_contact_timeout_s,
            events_at=setup.events_at, sinks=sinks, keep_rows=False, faults=sc.faults or None, warnings=warnings,
            hardware=sc.hardware,
        )  # fmt: skip
        self.loop.reset()

    def close(self) -> dict[str, Any]:
        """End the run (``ClosedLoop.finish``: "interrupted" if it had not ended), make metrics.json's document,
        write the outputs; idempotent. Returns the document."""
        if self._metrics is not None:
            return self._metrics
        try:
            traj = self.loop.finish()
            m = runner.metrics_document(self.scenario, self.controller, self.seed, self.sink, self.fault_sink,
                                        traj.steps, traj.dt, traj.wall_s, traj.cpu_s, self.prov)  # fmt: skip
            self._metrics = m
            if self.out_dir is not None:
                runner.write_json(self.out_dir / "metrics.json", m)
                if self.fig_sink is not None and self.fig_sink.steps > 1:
                    from mobman_mj.figures import write_figures

                    write_figures([(self.controller, self.fig_sink)], out_dir=self.out_dir / "figures")
        finally:
            self._stack.close()
        return m

    def metrics(self) -> dict[str, Any]:
        """metrics.json's document (``close`` first)."""
        if self._metrics is None:
            return self.close()
        return self._metrics
