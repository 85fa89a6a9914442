"""The same bits on every CPU path: runs under other OpenBLAS kernels, NumPy's SIMD dispatch restricted to its
baseline, and numba's code generated for a generic x86-64 write the very rows and metrics of the default path.

Each path is a subprocess running ``tests/portable_probe.py`` on the chattering seed law (paper scenario, where
a last-bit difference grows into a different run within a second), ``adaptive_robust_plus``, the noisy sensors,
a surface-step fault, the ideal world, TIAGo and the hardware models (paper_hardware: DC motors, encoders, a
filtered, delayed and noisy force sensor). The loop's own arithmetic is the project's fixed-order loops
(``mobman_mj.fixed_order``); MuJoCo and Pinocchio are compiled once for x86-64 and dispatch nothing at run time.
What is left platform-dependent (glibc's libm picks FMA variants of sin/cos/exp on CPUs with FMA) is in the
docs/portable.md, "Same numbers on every CPU".
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import session_generic_probe
from numpy._core import _multiarray_umath as umath
from portable_probe import GENERIC_ENV, RUNS, probe_env

from mobman_mj.rundiff import compare_runs

PROBE = Path(__file__).with_name("portable_probe.py")


def _has_avx512() -> bool:
    try:
        return " avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


#: NumPy's dispatched feature groups this machine has (their names change between NumPy versions: 2.4 has
#: X86_V3, X86_V4, AVX512_ICL, ...; a name NumPy does not know would be ignored, so they are asked of NumPy)
_DISPATCHED = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]

#: name -> (environment, what the probe must report for the path to have taken effect)
PATHS = {
    "openblas_haswell": ({"OPENBLAS_CORETYPE": "Haswell"}, {"openblas_kernel": "Haswell"}),
    "openblas_prescott": ({"OPENBLAS_CORETYPE": "Prescott"}, {"openblas_kernel": "Prescott"}),
    "numpy_baseline_only": ({"NPY_DISABLE_CPU_FEATURES": " ".join(_DISPATCHED)}, {"numpy_dispatch_on": []}),
    "numba_generic_cpu": (GENERIC_ENV, {"numba_cpu": "generic"}),
}
if _has_avx512():
    PATHS["openblas_skylakex"] = ({"OPENBLAS_CORETYPE": "SkylakeX"}, {"openblas_kernel": "SkylakeX"})

pytestmark = pytest.mark.slow


def _probe(out: Path, env: dict[str, str]) -> dict[str, np.ndarray]:
    """The probe's runs under ``env``: run folders under ``out``, and the in-memory rows and metrics."""
    proc = subprocess.run(
        [sys.executable, "-P", str(PROBE), str(out), *RUNS], env=probe_env(dict(os.environ), env),
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out / "probe.npz") as f:
        return {k: f[k] for k in f.files}


def _probe_of(path: str, out: Path) -> tuple[Path, dict[str, np.ndarray]]:
    """The path's probe: the generic CPU's as the session's controller ran it beside the warm-up (its own empty
    cache: every kernel compiled for that CPU in this session; helpers.session_generic_probe), else run here into
    ``out``. Returns (its run folders' parent, its arrays)."""
    if path == "numba_generic_cpu" and (session := session_generic_probe()) is not None:
        rc, folder, stderr = session
        assert rc == 0, stderr[-3000:]
        with np.load(folder / "probe.npz") as f:
            return folder, {k: f[k] for k in f.files}
    return out, _probe(out, PATHS[path][0])


@pytest.fixture(scope="module")
def default_path(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    out = tmp_path_factory.mktemp("bits") / "default"
    return out, _probe(out, {})


def _kernel_name(reported: str) -> str:
    # OpenBLAS names the Prescott kernel after the older core it shares (Katmai); the request is what counts
    return "Prescott" if reported == "Katmai" else reported


@pytest.mark.parametrize("path", sorted(PATHS))
def test_every_run_writes_the_same_bits_on_another_cpu_path(path, default_path, tmp_path):
    _env, expect = PATHS[path]
    default_out, default = default_path
    other_out, other = _probe_of(path, tmp_path / path)
    seen = json.loads(str(other.pop("cpu_path")))
    seen["openblas_kernel"] = _kernel_name(seen["openblas_kernel"])
    assert {k: seen[k] for k in expect} == expect, f"the path {path} did not take effect: {seen}"
    ref = {k: v for k, v in default.items() if k != "cpu_path"}
    assert sorted(other) == sorted(ref)
    for key in sorted(ref):
        if key.endswith("/metrics"):
            assert json.loads(str(other[key])) == json.loads(str(ref[key])), key
        else:
            a, b = ref[key], other[key]
            assert a.shape == b.shape and a.shape[0] > 0, key
            # bit for bit: the same bytes (NaN where the run has no value, c_hat of laws without estimates)
            assert a.tobytes() == b.tobytes(), f"{key}: first difference at row {_first_row(a, b)}"
    # the files a user compares: metrics.json and rows.parquet, as `mobman diff` reads them (bit for bit)
    for spec in RUNS:
        name = spec.split(":")[0]
        diff = compare_runs(default_out / name, other_out / name)
        assert diff is None, f"{name}: {diff.describe()}"


def _first_row(a: np.ndarray, b: np.ndarray) -> int:
    diff = a.reshape(len(a), -1).view(np.uint8) != b.reshape(len(b), -1).view(np.uint8)
    return int(np.argmax(diff.any(axis=1)))
