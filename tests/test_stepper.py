"""The steppable closed loop (mobman_mj/stepper.py): stepped one step at a time, or in chunks of any size, it gives
``loop.run``'s rows and metrics bit for bit; a residual torque adds exactly itself to the command; ``observe`` is
the last row's; ``finish`` ends a run once; an ended loop refuses to step."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np
import pytest

from mobman_mj import controllers, overrides, runner, stepper
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError, LoopStateError
from mobman_mj.loop import Trajectory, run
from mobman_mj.scenario import make_controller
from mobman_mj.stepper import ClosedLoop

TIMING = ("timing",)


def _stepping(sizes):
    """A stand-in for ``loop.run`` (same arguments) that drives a ClosedLoop with steps of ``sizes``, cycled."""

    def stepped_run(**kwargs) -> Trajectory:
        loop = ClosedLoop(**kwargs)
        result = loop.reset()
        for n in itertools.cycle(sizes):
            if not result.running:
                break
            result = loop.step(n)
        return loop.finish()

    return stepped_run


def _scenario(name: str) -> scn.Scenario:
    sc = scn.resolve(name)
    if name == "fault_push":  # the push within the short run
        sc = overrides.apply_to(sc, {"faults[0].start_s": 0.1})
    return sc


def _run(monkeypatch, name: str, law: str, duration_s: float, sizes=None, **changes) -> runner.RunResult:
    """``runner.run_scenario`` of scenario ``name`` with the override ``changes`` (dotted keys), as it is (sizes
    None) or with its loop stepped in ``sizes``."""
    sc = overrides.apply_to(_scenario(name), changes)
    with monkeypatch.context() as m:
        if sizes is not None:
            m.setattr(runner, "run", _stepping(sizes))
        return runner.run_scenario(sc, law, duration_s=duration_s, record=False, figures=False)


def _assert_same_bits(a: runner.RunResult, b: runner.RunResult) -> None:
    assert a.traj.steps == b.traj.steps > 0
    assert a.traj.arrays.keys() == b.traj.arrays.keys()
    for name, col in a.traj.arrays.items():
        assert col.dtype == b.traj.arrays[name].dtype, name
        assert col.tobytes() == b.traj.arrays[name].tobytes(), f"column {name} differs"
    strip = {k: v for k, v in a.metrics.items() if k not in TIMING}
    assert strip == {k: v for k, v in b.metrics.items() if k not in TIMING}
    assert a.traj.events == b.traj.events
    assert (a.traj.status, a.traj.reason) == (b.traj.status, b.traj.reason)


CASES = [
    ("paper", "adaptive_robust", 0.3), ("paper", "pd", 0.3), ("fault_push", "adaptive_robust", 0.3),
    ("noisy", "adaptive_robust", 0.3), ("paper_ideal", "adaptive_robust", 0.1), ("tiago_table", "adaptive_robust", 0.2),
]  # fmt: skip


@pytest.mark.parametrize(("name", "law", "duration_s"), CASES, ids=[f"{s}-{c}" for s, c, _ in CASES])
def test_one_step_at_a_time_gives_the_runs_bits(monkeypatch, name, law, duration_s):
    whole = _run(monkeypatch, name, law, duration_s)
    stepped = _run(monkeypatch, name, law, duration_s, sizes=(1,))
    _assert_same_bits(whole, stepped)
    if name == "fault_push":  # the push early in the run knocks the tip off: an abort, after the fault's start
        assert whole.metrics["events"]["fault_start"] == 1
    else:
        assert whole.metrics["status"] == "completed"


def test_steps_in_odd_chunks_give_the_runs_bits(monkeypatch):
    whole = _run(monkeypatch, "noisy", "adaptive_robust", 0.25)
    _assert_same_bits(whole, _run(monkeypatch, "noisy", "adaptive_robust", 0.25, sizes=(7, 1, 333, 3, 999)))


#: a push on the platform that ends the run: the reduction's constraint guard (a MobmanError in the step), and
#: the lost-contact guard (after the step's row)
ABORTS = {"constraint": 300.0, "lost_contact": 2000.0}


@pytest.mark.parametrize("guard", ABORTS)
@pytest.mark.parametrize("sizes", [(1,), (5, 2, 11)], ids=["one", "odd"])
def test_a_run_that_aborts_gives_the_runs_bits_stepped(monkeypatch, guard, sizes):
    push = {"disturbance.cos_amp[0]": ABORTS[guard]}
    whole = _run(monkeypatch, "paper", "adaptive_robust", 0.5, **push)
    _assert_same_bits(whole, _run(monkeypatch, "paper", "adaptive_robust", 0.5, sizes=sizes, **push))
    assert whole.metrics["status"] == "aborted" and whole.traj.steps < 500
    assert ("contact lost" in whole.metrics["reason"]) == (guard == "lost_contact")


def _loop(name: str = "paper", law: str = "adaptive_robust", duration_s: float = 0.05, **kwargs) -> ClosedLoop:
    sc = _scenario(name)
    setup = runner.build(sc)
    start = functools.partial(setup.reduction.inertia_diagonal, setup.q0)  # (gains scaled by the start's inertia)
    return ClosedLoop(
        plant=setup.plant, reduction=setup.reduction,
        controller=make_controller(sc, law, setup.reduction.dims, inertia=start),
        reference=sc.reference.build(), q0=setup.q0, duration_s=duration_s, disturbance=sc.disturbance.build(),
        sensors=sc.sensors.build(), seed=sc.seed, events_at=setup.events_at, **kwargs,
    )  # fmt: skip


def test_a_zero_residual_gives_the_same_bits():
    a, b = _loop(), _loop()
    a.reset(), b.reset()
    while a.running:
        a.step(5)
        b.step(5, residual=np.zeros(4))
    ta, tb = a.finish(), b.finish()
    assert ta.steps == tb.steps == 50
    for name, col in ta.arrays.items():
        assert col.tobytes() == tb.arrays[name].tobytes(), name


def test_a_residual_adds_exactly_itself_to_the_command_before_clipping():
    residual = np.array([0.25, -0.5, 0.125, -2.0])
    plain, pushed = _loop(), _loop()
    plain.reset(), pushed.reset()
    plain.step()
    pushed.step(residual=residual)
    law_tau = plain.observe().tau_cmd
    obs = pushed.observe()
    np.testing.assert_array_equal(obs.tau_cmd, law_tau + residual)  # the same law torque at the first step
    assert not np.array_equal(obs.tau_cmd, law_tau)
    plain.finish(), pushed.finish()


def test_a_residual_goes_through_the_clipping():
    plain, pushed = _loop(), _loop()
    plain.reset(), pushed.reset()
    plain.step()
    big = np.array([1e4, 0.0, 0.0, 0.0])
    pushed.step(residual=big)
    law_tau, obs = plain.observe().tau_cmd, pushed.observe()
    np.testing.assert_array_equal(obs.tau_cmd, law_tau + big)  # commanded: the whole sum
    assert obs.tau[0] < obs.tau_cmd[0]  # applied: clipped to the wheel's range
    np.testing.assert_array_equal(obs.tau[1:], plain.observe().tau[1:])
    assert pushed.finish().saturated[0] and not plain.finish().saturated[0]


def test_a_residual_of_the_wrong_size_is_refused():
    loop = _loop()
    loop.reset()
    with pytest.raises(InvalidParameterError, match="residual"):
        loop.step(residual=np.zeros(3))
    with pytest.raises(InvalidParameterError, match="n = 0"):
        loop.step(0)
    assert loop.running
    loop.finish()


@pytest.mark.parametrize("name", ["paper", "tiago_table"])
def test_observe_is_sized_by_the_robot_and_holds_the_last_row(name):
    loop = _loop(name, duration_s=0.02)
    loop.reset()
    dims = loop.reduction.dims
    first = loop.observe()
    assert first.steps == 0 and first.zeta.shape == (dims.nz,) and np.isnan(first.tau).all()
    loop.step(7)
    obs = loop.observe()
    assert obs.zeta.shape == obs.zeta_dot.shape == obs.zeta_ref.shape == obs.zeta_ref_dot.shape == (dims.nz,)
    assert obs.tau.shape == obs.tau_cmd.shape == (dims.ntau,)
    assert obs.steps == 7 and obs.status == "running"
    obs.zeta[:] = np.nan  # a copy: the loop is untouched
    assert not np.isnan(loop.observe().zeta).any()
    loop.step(1_000)  # to the end
    last = loop.observe()
    done = loop.finish()
    k = done.steps - 1
    assert last.steps == done.steps == 20 and last.status == "completed"
    assert last.t == done.t[k]
    for field, column in [
        ("zeta", "zeta"), ("zeta_dot", "zetad"), ("zeta_ref", "zeta_d"), ("zeta_ref_dot", "zeta_d1"),
        ("lambda_h", "lambda_h"), ("lambda_h_measured", "lambda_h_measured"), ("lambda_ref", "lambda_hd"),
        ("tau_cmd", "tau_cmd"), ("tau", "tau"),
    ]:  # fmt: skip
        np.testing.assert_array_equal(getattr(last, field), getattr(done, column)[k], err_msg=field)
    assert loop.observe().steps == 20  # and after finish


def test_finish_twice_is_harmless_and_ends_every_sink_once():
    ends = []

    class Counting:
        def begin(self, *, dt, total_steps): ...
        def write(self, rows, start): ...
        def event(self, event): ...
        def end(self, *, status, reason):
            ends.append(status)

    loop = _loop(sinks=[Counting()])
    loop.reset()
    loop.step(1_000)
    first = loop.finish()
    assert loop.finish() is first
    assert ends == ["completed"] and first.status == "completed"


def test_stopping_early_is_interrupted_with_the_rows_so_far():
    loop = _loop()
    loop.reset()
    loop.step(12)
    traj = loop.finish()
    assert traj.status == "interrupted" and "stopped by the caller after 12 of 50 steps" in traj.reason
    assert traj.steps == 12 and [e.kind for e in traj.events][-1] == "interrupt"


def test_an_abort_ends_stepping_as_run_does():
    loop = _loop()
    loop.reset()
    loop.step(3)
    result = loop.step(10, residual=np.array([np.inf, 0.0, 0.0, 0.0]))
    assert not result.running and result.status == "aborted" and "non-finite torque" in result.reason
    assert result.steps == 3  # the bad command is never applied: no row
    traj = loop.finish()
    assert traj.status == "aborted" and traj.steps == 3 and traj.events[-1].kind == "abort"
    with pytest.raises(LoopStateError, match="the run ended \\(aborted"):
        loop.step()


def test_stepping_before_reset_or_after_the_end_raises_a_typed_error():
    loop = _loop(duration_s=0.003)
    with pytest.raises(LoopStateError, match="step: the loop is not reset"):
        loop.step()
    with pytest.raises(LoopStateError, match="finish: the loop is not reset"):
        loop.finish()
    loop.reset()
    assert loop.step(2).running and not loop.step(2).running  # 3 steps: the second call takes one
    assert loop.status == "completed" and loop.steps == 3
    with pytest.raises(LoopStateError, match="the run ended \\(completed\\)"):
        loop.step()
    loop.finish()
    with pytest.raises(LoopStateError, match="runs once"):
        loop.reset()


def test_an_exception_in_a_step_ends_the_run_and_reraises():
    class Failing:
        def begin(self, *, dt, total_steps): ...
        def write(self, rows, start): ...
        def event(self, event):
            raise RuntimeError("the sink broke")

        def end(self, *, status, reason):
            self.ended = (status, reason)

    sink = Failing()
    loop = _loop(sinks=[sink], stop=None)
    loop.reset()
    loop.stop.request("asked")  # the interrupt event reaches the failing sink
    with pytest.raises(RuntimeError, match="the sink broke"):
        loop.step()
    assert sink.ended == ("aborted", "RuntimeError: the sink broke")
    assert not loop.running and loop.finish().status == "aborted"


def test_run_is_the_stepper_with_one_call():
    sc = _scenario("paper")
    setup = runner.build(sc)
    traj = run(
        plant=setup.plant, reduction=setup.reduction, controller=make_controller(sc, "pd", setup.reduction.dims),
        reference=sc.reference.build(), q0=setup.q0, duration_s=0.01,
    )  # fmt: skip
    assert traj.status == "completed" and traj.steps == 10


def test_the_docs_example_runs():
    text = (Path(__file__).resolve().parent.parent / "docs" / "control-step.md").read_text()
    section = text.split("## Driving the loop step by step", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) == 6
    sc = scn.resolve("paper")
    s = runner.build(sc)
    law = make_controller(sc, "pd", s.reduction.dims)
    names = {"ClosedLoop": ClosedLoop, "np": np, "s": s, "law": law, "ref": sc.reference.build(), "print": print}
    exec(code, names)
    assert names["traj"].status == "completed" and names["traj"].steps == 2000
    assert names["obs"].steps == 1990  # observed while running: before the last call's 10 steps


LEAN_CASES = [("paper", 0.15), ("paper_ideal", 0.05), ("tiago_table", 0.05)]


@pytest.mark.parametrize("law", sorted(controllers.CONTROLLERS))
@pytest.mark.parametrize(("name", "duration_s"), LEAN_CASES, ids=[s for s, _ in LEAN_CASES])
def test_the_lean_loop_gives_the_full_loops_bits(monkeypatch, name, duration_s, law):
    """``step``'s lean loop (no faults, ideal sensors, no events, no residual) against the full loop it trims."""
    calls = []
    with monkeypatch.context() as m:  # (counting that the lean loop ran)
        lean_steps = stepper.ClosedLoop._lean_steps
        m.setattr(stepper.ClosedLoop, "_lean_steps", lambda self, *a: calls.append(a) or lean_steps(self, *a))
        lean = _run(monkeypatch, name, law, duration_s)
    assert calls, "the lean loop did not run"
    with monkeypatch.context() as m:
        m.setattr(stepper, "LEAN_LOOP", False)
        full = _run(monkeypatch, name, law, duration_s)
    _assert_same_bits(lean, full)


def test_compiling_during_a_run_is_timed_apart_from_it():
    """A kernel compiled inside the loop (here a law's first call of a fresh numba function) is counted in
    ``Trajectory.compile_s``, part of the wall time; a second run, with it compiled, counts none."""
    import numba

    from mobman_mj.controllers.pd import PD

    @numba.njit  # a new function: no cache holds it
    def doubled(tau):
        return tau * 2.0 * 0.5

    class Compiling(PD):
        def compute(self, inp):
            return doubled(super().compute(inp))

    trajs = []
    for _ in range(2):
        sc = _scenario("paper")
        setup = runner.build(sc)
        trajs.append(run(
            plant=setup.plant, reduction=setup.reduction, controller=Compiling(dims=setup.reduction.dims),
            reference=sc.reference.build(), q0=setup.q0, duration_s=0.01, keep_rows=False,
        ))  # fmt: skip
    first, second = trajs
    assert first.status == second.status == "completed"
    assert 0.0 < first.compile_s < first.wall_s
    assert second.compile_s == 0.0


@pytest.mark.parametrize("name", ["paper", "paper_ideal"], ids=["actuation-exposed", "actuation-not-exposed"])
def test_the_lean_loop_aborts_on_a_non_finite_torque_as_the_full_loop(monkeypatch, name):
    """A non-finite torque ends the lean loop with the full loop's rows, reason and plant command: nothing of the
    bad step is actuated or written, on a plant that exposes its actuation (MuJoCo's: one compiled call,
    ``loop.actuate_and_row``) and on one that does not (the ideal plant: the three calls)."""
    from mobman_mj.controllers.pd import PD

    class NaNLater(PD):
        def compute(self, inp):
            tau = super().compute(inp)
            return tau * np.nan if inp.t > 0.005 else tau

    out = {}
    for lean in (True, False):
        with monkeypatch.context() as m:
            m.setattr(stepper, "LEAN_LOOP", lean)
            sc = _scenario(name)
            setup = runner.build(sc)
            traj = run(plant=setup.plant, reduction=setup.reduction, controller=NaNLater(dims=setup.reduction.dims),
                       reference=sc.reference.build(), q0=setup.q0, duration_s=0.02)  # fmt: skip
            out[lean] = (traj, setup.plant.tau_applied.copy())
    (a, tau_a), (b, tau_b) = out[True], out[False]
    assert a.status == b.status == "aborted" and "non-finite torque" in a.reason and a.reason == b.reason
    assert a.steps == b.steps > 0
    for col, arr in a.arrays.items():
        assert arr.tobytes() == b.arrays[col].tobytes(), col
    assert np.isfinite(tau_a).all() and tau_a.tobytes() == tau_b.tobytes()


class _SeenInputs(controllers.Controller):
    """A plain law that keeps what it was given of every nominal coordinate (ControlInput.q, q_dot) at each step."""

    name = "seen_inputs"
    Gains = controllers.MotionForceGains

    def reset(self) -> None:
        super().reset()
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []

    def law(self, inp):
        self.seen.append((inp.q.copy(), inp.q_dot.copy()))
        return inp.red.GL.copy(), inp.lambda_ref


@pytest.mark.parametrize("name", ["paper", "noisy", "tiago_table"])
def test_the_law_sees_every_nominal_coordinate_as_measured(name):
    """ControlInput.q and q_dot (nq,) are the sensors' output of every nominal coordinate (the rows' q_measured,
    qd_measured) at each control step: the true measurement under ideal sensors (paper: the lean loop; tiago_table:
    nq 15), the sensor model's under noisy (the full loop)."""
    sc = _scenario(name)
    setup = runner.build(sc)
    law = _SeenInputs(dims=setup.reduction.dims)
    loop = ClosedLoop(
        plant=setup.plant, reduction=setup.reduction, controller=law, reference=sc.reference.build(), q0=setup.q0,
        duration_s=0.02, disturbance=sc.disturbance.build(), sensors=sc.sensors.build(), seed=sc.seed,
    )  # fmt: skip
    loop.reset()
    loop.step(1_000)
    done = loop.finish()
    assert done.steps == len(law.seen) > 0
    nq = setup.reduction.dims.nq
    for k, (q, q_dot) in enumerate(law.seen):
        assert q.shape == q_dot.shape == (nq,)
        np.testing.assert_array_equal(q, done.q_measured[k])
        np.testing.assert_array_equal(q_dot, done.qd_measured[k])
    if name == "noisy":  # the sensor model's output, not the truth
        assert not np.array_equal(done.qd_measured[: done.steps], done.qd[: done.steps])
