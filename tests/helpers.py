"""Helpers shared by the tests: the scene files, random robot states, discrepancy measures."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

from mobman_mj import resources

REPO = Path(__file__).resolve().parent.parent
MODELS = resources.models_dir()
SURFACE = MODELS / "scene_surface.xml"
WALL = MODELS / "scene_wall.xml"
SCENES = {"surface": SURFACE, "wall": WALL}
BASELINES = REPO / "tests" / "baselines"  # the project's regression baselines


@functools.cache
def shipped_run(scenario: str, law: str, plant: str | None = None):
    """The full-length run of the shipped ``scenario`` with ``law`` (``plant``: the scenario's engine, or
    "mujoco" / "ideal"), with recording, figures and rows off: a ``runner.RunResult``, computed once per test
    process. Tests only read it.

    Several test files check the same full-length runs (the regression against the baselines, the fault lists,
    the two worlds): each test reading one carries :func:`shipped_group`'s mark, and ``make test`` runs pytest-xdist
    with ``--dist loadgroup``, so the tests of one run land in one process and the run is simulated once.
    """
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    return run_scenario(scn.resolve(scenario), law, record=False, figures=False, keep_rows=False, plant=plant)


#: set by tests/conftest.py in a pytest-xdist controller: the folder of this session's kernel warm-up
#: (tests/warm_kernels.py --warmup): cache/ (the compiled kernels), ready (written once they are all in), scan.out
#: and scan.err (its output), done (its exit status, written once it has ended); the workers inherit it
WARM_ENV = "MOBMAN_TEST_WARM_DIR"


def wait_for_warm_up(*, ended: bool = False) -> Path | None:
    """The folder of this session's kernel warm-up (None outside a pytest-xdist session) once its cache is filled
    (``ready``) or it has ended (``done``: its exit status); with ``ended``, once it has ended (its scan read)."""
    import os
    import time

    folder = os.environ.get(WARM_ENV)
    if not folder:
        return None
    marks = (Path(folder) / "done",) if ended else (Path(folder) / "ready", Path(folder) / "done")
    while not any(m.exists() for m in marks):
        time.sleep(0.05)
    return Path(folder)


#: set by tests/conftest.py in a pytest-xdist controller of a session that runs the slow tests: the folder where
#: tests/portable_probe.py runs for numba's generic CPU beside the warm-up (its runs and probe.npz, cache/ its own
#: empty cache, probe.err, done: its exit status once it has ended)
GENERIC_ENV_VAR = "MOBMAN_TEST_GENERIC_PROBE_DIR"


def session_generic_probe() -> tuple[int, Path, str] | None:
    """(exit status, folder, stderr) of this session's generic-CPU probe once it has ended (tests/conftest.py);
    None where the session did not start one."""
    import os
    import time

    folder = os.environ.get(GENERIC_ENV_VAR)
    if not folder:
        return None
    done = Path(folder) / "done"
    while not done.exists():
        time.sleep(0.05)
    return int(done.read_text()), Path(folder), (Path(folder) / "probe.err").read_text()


def session_kernel_scan() -> tuple[int, str, str] | None:
    """(exit status, stdout, stderr) of this session's tests/warm_kernels.py, run by the controller into an empty
    cache (tests/conftest.py); None outside a pytest-xdist session."""
    folder = wait_for_warm_up(ended=True)
    if folder is None:
        return None
    rc = int((folder / "done").read_text())
    return rc, (folder / "scan.out").read_text(), (folder / "scan.err").read_text()


def shipped_group(scenario: str, law: str, plant: str | None = None) -> pytest.MarkDecorator:
    """The xdist group of :func:`shipped_run`'s run: the tests reading it go to one test process."""
    return pytest.mark.xdist_group(f"shipped-{scenario}-{law}-{plant or 'default'}")


def shipped_case(scenario: str, law: str, plant: str | None = None):
    """A ``pytest.param(scenario, law)`` in its run's group (:func:`shipped_group`), id ``scenario-law``."""
    return pytest.param(scenario, law, marks=shipped_group(scenario, law, plant), id=f"{scenario}-{law}")


def random_robot_states(seed: int, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` random nominal states ``(q (7,), q' (7,))`` with the heading in (-pi, pi)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = np.empty(7)
        q[:2] = rng.uniform(-3.0, 3.0, 2)
        q[2] = rng.uniform(-math.pi, math.pi)
        q[3:5] = rng.uniform(-4.0, 4.0, 2)
        q[5] = rng.uniform(-math.pi, math.pi)
        q[6] = rng.uniform(-0.5 * math.pi, 0.5 * math.pi)
        qd = rng.normal(0.0, 1.5, 7)
        out.append((q, qd))
    return out


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| relative to max |b| (b is the reference; it must not vanish)."""
    scale = float(np.max(np.abs(b)))
    assert scale > 0.0, "reference is zero: a relative error is meaningless"
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / scale


def toml_value(v) -> str:
    """``v`` as a TOML value (inline tables and arrays at any depth; inf and nan as TOML writes them)."""
    import datetime
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")  # a TOML basic string
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_value(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def toml_text(data: dict) -> str:
    """A TOML document holding ``data`` (each top-level key on its own line, tables inline)."""
    return "".join(f"{toml_value(str(k))} = {toml_value(v)}\n" for k, v in data.items())


def cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """Run `mobman` in-process: (exit status, stdout, stderr); no traceback in any case."""
    from mobman_mj.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    assert "Traceback" not in out.err, out.err
    return rc, out.out, out.err


def replay_law(taus: np.ndarray, dims):
    """An open-loop law for ``dims``' robot that replays ``taus`` (steps, ntau) (N m), one row per control step,
    and records what it sees each step in ``.seen``: [zeta, zeta', lambda_h] (2 nz + 1,)."""
    from mobman_mj import controllers

    class Replay(controllers.Controller):
        name = "replay"
        summary = "replays torques"

        def __init__(self):
            super().__init__(dims=dims)
            self.taus = taus
            self.seen: list[np.ndarray] = []

        def reset(self) -> None:
            super().reset()
            self.seen = []

        def law(self, inp):  # pragma: no cover - compute replays
            raise NotImplementedError

        def compute(self, inp) -> np.ndarray:
            self.seen.append(np.array([*inp.zeta, *inp.zeta_dot, inp.lambda_h]))
            self.tau[:] = self.taus[len(self.seen) - 1]
            return self.tau

    return Replay()


def ideal_two_link(timestep: float | None = None):
    """The ideal plant of the 2-link surface scene with the exact model, and an exact nominal reduction:
    ``(ideal.IdealPlant, reduction.Reduction)``; ``timestep`` (s): the scene's, else the model's."""
    from mobman_mj.constraints import DriveGeometry, PlaneSurface
    from mobman_mj.coordinates import JOINTS
    from mobman_mj.dims import TWO_LINK
    from mobman_mj.ideal import IdealPlant, mjcf_payload_step
    from mobman_mj.plant import Plant
    from mobman_mj.reduction import Reduction
    from mobman_mj.robots import SEED_ROBOT, get
    from mobman_mj.robots.pinocchio_model import build_nominal

    scene = Plant.from_mjcf(SURFACE)
    if timestep is not None:
        scene.model.opt.timestep = timestep
    geo, surf = DriveGeometry.from_model(scene.model), PlaneSurface.from_model(scene.model)
    seed = get(SEED_ROBOT)
    red = Reduction(build_nominal(seed, scene=SURFACE), geo, surf, dims=TWO_LINK, joints=JOINTS)
    plant = IdealPlant(scene, build_nominal(seed, scene=SURFACE), geometry=geo, surface=surf, dims=red.dims,
                       joints=red.joints, payload_step=mjcf_payload_step)  # fmt: skip
    return plant, red


def _two_link_measurement():
    from mobman_mj.dims import TWO_LINK
    from mobman_mj.measurement import MEASUREMENT_NAMES, layout

    off, size = layout(TWO_LINK)
    return (size, *(off[n] for n in MEASUREMENT_NAMES))


#: the seed's 2-link robot's flat measurement: its size and each field's offset (``measurement.layout``)
MEASUREMENT_SIZE, MF_Q, MF_QD, MF_WN, MF_CP, MF_TILT, MF_SLIP, MF_LAM, MF_INC, MF_LSENS = _two_link_measurement()
