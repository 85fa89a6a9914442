"""Runs a few short closed loops into run folders (metrics.json, rows.parquet) under OUT, and writes their
in-memory rows and metrics to OUT/probe.npz (tests/test_portable_bits.py).

Started in a subprocess under another CPU path (an OpenBLAS kernel, NumPy's SIMD dispatch restricted, numba's
code generated for another CPU), so that the test can compare the bits each path writes.

    python -P tests/portable_probe.py OUT NAME:SCENARIO:LAW:DURATION_S ...
"""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

import numpy as np

#: the runs each CPU path writes (NAME:SCENARIO:LAW:DURATION_S): the chattering seed law (paper, where a last-bit
#: difference grows into a different run within a second), adaptive_robust_plus, the noisy sensors, a surface-step
#: fault, the ideal world, TIAGo and the hardware models
RUNS = (
    "seed_law:paper:adaptive_robust:2",
    "plus:paper:adaptive_robust_plus:2",
    "noisy:noisy:adaptive_robust_plus:1",
    "surface_step:fault_step:adaptive_robust:2",
    "ideal:paper_ideal:adaptive_robust:1",
    "tiago:tiago_table:adaptive_robust:1",
    "hardware:paper_hardware:adaptive_robust_plus:1",
)
#: numba's code for a generic x86-64: the path whose probe compiles every kernel anew (tests/conftest.py starts it
#: beside the session's warm-up)
GENERIC_ENV = {"NUMBA_CPU_NAME": "generic"}
#: the variables a path sets, taken out of the parent's environment first
PATH_VARIABLES = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")


def probe_env(base: dict[str, str], env: dict[str, str]) -> dict[str, str]:
    """The probe's environment for a path: ``base`` without the path variables, then ``env``."""
    return {**{k: v for k, v in base.items() if k not in PATH_VARIABLES}, **env}


#: metrics about the machine and the clock, not the run's numbers
MACHINE_KEYS = ("timing", "versions", "determinism", "provenance", "scenario_file", "platform")


def cpu_path() -> dict[str, object]:
    """What this process's CPU path is: OpenBLAS's kernel (asked of NumPy's bundled OpenBLAS), NumPy's
    dispatched features left on, and the CPU numba generates code for; so the test can tell a path took effect."""
    import ctypes
    import glob
    import os

    import numba
    from numpy._core import _multiarray_umath as umath

    kernel = "unknown"
    base = os.path.dirname(np.__file__)
    for path in sorted(glob.glob(os.path.join(base, os.pardir, "numpy.libs", "libscipy_openblas64_*"))):
        with contextlib.suppress(OSError, AttributeError):
            core = ctypes.CDLL(path).scipy_openblas_get_corename64_
            core.restype = ctypes.c_char_p
            kernel = core().decode()
    return {
        "openblas_kernel": kernel,
        "numpy_dispatch_on": sorted(f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)),
        "numba_cpu": numba.config.CPU_NAME or "host",
    }


def main(out: str, specs: list[str]) -> None:
    from mobman_mj import scenario as scn  # (here: tests/conftest.py imports this module's RUNS before numba)
    from mobman_mj.runner import run_scenario

    arrays: dict[str, np.ndarray] = {"cpu_path": np.array(json.dumps(cpu_path()))}
    for spec in specs:
        name, scenario, law, duration = spec.split(":")
        res = run_scenario(
            scn.resolve(scenario), law, duration_s=float(duration), out_dir=Path(out) / name, rows=True, record=False,
            figures=False,
        )  # fmt: skip
        for column, values in res.traj.arrays.items():
            arrays[f"{name}/rows/{column}"] = values[: res.traj.steps]
        metrics = {k: v for k, v in res.metrics.items() if k not in MACHINE_KEYS}
        arrays[f"{name}/metrics"] = np.array(json.dumps(metrics, sort_keys=True))
    np.savez(Path(out) / "probe.npz", **arrays)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
