"""``mobman_mj.fixed_order``: each product equals a plain Python loop in index order bit for bit, agrees with
NumPy's (a BLAS in some other order) within the rounding bound of a sum of n products, and no compiled kernel of
the package calls a BLAS or LAPACK or fuses a multiply and an add."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mobman_mj import fixed_order as fo

EPS = np.finfo(float).eps


def plain_dot(a, b) -> float:
    acc = 0.0
    for i in range(len(a)):
        acc += float(a[i]) * float(b[i])
    return acc


def gamma(n: int) -> float:
    """Higham's gamma_n = n u / (1 - n u), u = eps/2: any order of a sum of n products is within gamma_n of the
    exact sum, times the sum of the terms' magnitudes; two orders are within twice that of each other."""
    u = EPS / 2
    return n * u / (1 - n * u)


sizes = st.integers(min_value=1, max_value=12)
seeds = st.integers(min_value=0, max_value=2**32 - 1)


@settings(max_examples=60, deadline=None)
@given(m=sizes, n=sizes, seed=seeds)
def test_matvec_is_the_plain_loop(m, n, seed):
    rng = np.random.default_rng(seed)
    A, x, y = rng.normal(size=(m, n)), rng.normal(size=n), np.empty(m)
    fo.matvec(A, x, y)
    assert y.tobytes() == np.array([plain_dot(A[i], x) for i in range(m)]).tobytes()


@settings(max_examples=60, deadline=None)
@given(m=sizes, n=sizes, seed=seeds)
def test_vecmat_is_the_plain_loop(m, n, seed):
    rng = np.random.default_rng(seed)
    A, z, y = rng.normal(size=(m, n)), rng.normal(size=m), np.empty(n)
    fo.vecmat(z, A, y)
    assert y.tobytes() == np.array([plain_dot(z, A[:, j]) for j in range(n)]).tobytes()


@settings(max_examples=40, deadline=None)
@given(m=sizes, k=sizes, n=sizes, seed=seeds)
def test_matmul_and_matmul_t_are_the_plain_loop(m, k, n, seed):
    rng = np.random.default_rng(seed)
    A, B, Bt = rng.normal(size=(m, k)), rng.normal(size=(k, n)), rng.normal(size=(n, k))
    C, Ct = np.empty((m, n)), np.empty((m, n))
    fo.matmul(A, B, C)
    fo.matmul_t(A, Bt, Ct)
    assert C.tobytes() == np.array([[plain_dot(A[i], B[:, j]) for j in range(n)] for i in range(m)]).tobytes()
    assert Ct.tobytes() == np.array([[plain_dot(A[i], Bt[j]) for j in range(n)] for i in range(m)]).tobytes()


@settings(max_examples=60, deadline=None)
@given(n=st.integers(min_value=1, max_value=64), seed=seeds)
def test_dot_agrees_with_numpy_within_the_rounding_bound_of_its_order(n, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4, n), rng.normal(size=n)
    assert fo.dot(a, b) == plain_dot(a, b)
    assert abs(fo.dot(a, b) - float(a @ b)) <= 2 * gamma(n) * float(np.abs(a * b).sum())


@pytest.mark.parametrize("n", [1, 2, 3, 4, 9, 12])
def test_spd_inverse_inverts_within_the_condition_bound(n):
    rng = np.random.default_rng(n)
    Q = rng.normal(size=(n, n))
    A = Q @ Q.T + n * np.eye(n)
    inv = np.empty((n, n))
    assert fo.spd_inverse(A, inv)
    np.testing.assert_allclose(A @ inv, np.eye(n), atol=50 * n * EPS * np.linalg.cond(A))


def test_spd_inverse_refuses_a_matrix_that_is_not_positive_definite():
    inv = np.empty((2, 2))
    assert not fo.spd_inverse(np.array([[1.0, 2.0], [2.0, 1.0]]), inv)  # eigenvalues 3 and -1
    assert not fo.spd_inverse(np.array([[0.0, 0.0], [0.0, 1.0]]), inv)


PROBE = Path(__file__).with_name("warm_kernels.py")


def _scan_run(tmp_path) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of tests/warm_kernels.py run with an empty cache: this session's own run when
    the controller started one (tests/conftest.py, under pytest-xdist: it fills the workers' cache too), else a
    subprocess run here."""
    from helpers import session_kernel_scan

    session_scan = session_kernel_scan()
    if session_scan is not None:
        return session_scan
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-P", str(PROBE)], env=env, capture_output=True, text=True)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.slow
def test_no_compiled_kernel_calls_a_blas_or_fuses_a_multiply_add(tmp_path):
    """Every numba kernel the package compiled for short runs of every built-in law, the ideal world, the sensor
    model and TIAGo: its LLVM IR has no fast-math flags, no fma/fmuladd, no call into numba's BLAS/LAPACK
    helpers; its machine code has no FMA instruction. In a process with an empty cache, so every kernel is
    compiled there (a kernel loaded from the cache has no IR to read): tests/warm_kernels.py."""
    rc, stdout, stderr = _scan_run(tmp_path)
    assert rc == 0, stderr[-3000:]
    lines = stdout.strip().splitlines()
    assert lines[-1].startswith("kernels scanned: ") and int(lines[-1].split(": ")[1]) >= 10, stdout
    assert lines[:-1] == [], "\n".join(lines[:-1])
