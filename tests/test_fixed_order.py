"""``mobman_mj.fixed_order``: each product equals a plain Python loop in index order bit for bit, agrees with
NumPy's (a BLAS in some other order) within the rounding bound of a sum of n products, and no compiled kernel of
the package calls a BLAS or LAPACK or fuses a multiply and an add."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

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


_SCAN = textwrap.dedent(
    """
    import re, sys
    import numba
    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario
    for name, law in (("paper", "adaptive_robust"), ("paper", "adaptive_robust_plus"), ("paper", "model_based"),
                      ("paper", "robust"), ("paper", "pd"), ("paper_ideal", "adaptive_robust"),
                      ("noisy", "adaptive_robust_plus"), ("tiago_table", "adaptive_robust_plus")):
        run_scenario(scn.resolve(name), law, duration_s=0.05, record=False, figures=False)
    # substrings, on purpose: a kernel's variable named like a BLAS routine (z_ddot) matches too; name it otherwise
    bad = re.compile(
        r"llvm\\.fma|llvm\\.fmuladd|\\bcontract\\b|\\bfast\\b|reassoc|numba_x+\\w*|cblas|gemv|gemm|ddot|lapack", re.I
    )
    seen = 0
    for mod in [m for k, m in sorted(sys.modules.items()) if k.startswith("mobman_mj") and m is not None]:
        for attr, obj in sorted(vars(mod).items()):
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.signatures:
                for sig, ir in obj.inspect_llvm().items():
                    seen += 1
                    hits = sorted(set(bad.findall(ir)))
                    if hits:
                        print(f"{mod.__name__}.{attr}{sig}: {hits}")
                for sig, asm in obj.inspect_asm().items():
                    if re.search(r"\\bv?fn?m(add|sub)\\d+[sp]d", asm):
                        print(f"{mod.__name__}.{attr}{sig}: an FMA instruction")
    print(f"kernels scanned: {seen}")
    """
)


@pytest.mark.slow
def test_no_compiled_kernel_calls_a_blas_or_fuses_a_multiply_add(tmp_path):
    """Every numba kernel the package compiled for short runs of every built-in law, the ideal world, the sensor
    model and TIAGo: its LLVM IR has no fast-math flags, no fma/fmuladd, no call into numba's BLAS/LAPACK
    helpers; its machine code has no FMA instruction. In a subprocess with an empty cache, so every kernel is
    compiled there (a kernel loaded from the cache has no IR to read)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-P", "-c", _SCAN], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    assert lines[-1].startswith("kernels scanned: ") and int(lines[-1].split(": ")[1]) >= 10, proc.stdout
    assert lines[:-1] == [], "\n".join(lines[:-1])
