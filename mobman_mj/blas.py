"""NumPy's small matrix products, callable from numba kernels, with NumPy's exact results.

NumPy computes ``A @ x``, ``z @ A`` and ``a @ b`` on float64 arrays through its BLAS
(``cblas_dgemv``, ``cblas_ddot``); the BLAS kernels use fused multiply-adds in an order of their own,
which differs from a plain loop in the last bit. The control laws are compiled with numba
but must give the very numbers their NumPy form gives (the closed loop amplifies last-bit
differences in the chattering laws). So the kernels call the same BLAS functions, with the
arguments NumPy passes (``numpy/_core/src/umath/matmul.c.src``: ``gemv`` and ``DOUBLE_dot``),
through ``numba.types.ExternalFunction`` symbols bound to NumPy's bundled OpenBLAS (this
keeps numba's on-disk cache usable).

``EXACT`` says whether that library was found. Without it (a NumPy built against another
BLAS) the same functions fall back to plain loops: results then agree with NumPy only to
rounding.

    matvec(A, x, y)   y = A @ x      A (m, n) C-contiguous, x (n,), y (m,)
    vecmat(z, A, y)   y = z @ A      z (m,), A (m, n) C-contiguous, y (n,)
    dot(a, b)         a @ b          a, b (n,) contiguous
"""

from __future__ import annotations

import ctypes
import glob
import os

import numba
import numpy as np
from numba import types

_COL_MAJOR, _ROW_MAJOR, _TRANS = 102, 101, 112


_CONFIG = "not found"  # the library's own description: version, build and the CPU kernel it chose


def _find_openblas() -> tuple[int, int] | None:
    """Addresses of NumPy's bundled scipy-openblas64 ``cblas_dgemv`` and ``cblas_ddot``, or None."""
    global _CONFIG
    base = os.path.dirname(os.path.abspath(np.__file__))
    candidates = []
    for d in (os.path.join(base, os.pardir, "numpy.libs"), os.path.join(base, ".dylibs")):
        candidates += sorted(glob.glob(os.path.join(d, "libscipy_openblas64_*")))
    for path in candidates:
        try:
            lib = ctypes.CDLL(path)
            gemv, ddot = lib.scipy_cblas_dgemv64_, lib.scipy_cblas_ddot64_
        except (OSError, AttributeError):
            continue
        try:
            cfg, core = lib.scipy_openblas_get_config64_, lib.scipy_openblas_get_corename64_
            cfg.restype = core.restype = ctypes.c_char_p
            _CONFIG = f"{cfg().decode().split()[1]}, kernel {core().decode()}"
        except (AttributeError, IndexError, UnicodeDecodeError):
            _CONFIG = "found (version unknown)"
        return ctypes.cast(gemv, ctypes.c_void_p).value, ctypes.cast(ddot, ctypes.c_void_p).value
    return None


_ADDR = _find_openblas()
EXACT = _ADDR is not None


def describe() -> str:
    """What the laws' products depend on, for the metrics' determinism record: OpenBLAS's version and the
    CPU kernel it dispatched to (its results can differ by kernel in the last bit), or the fallback."""
    return f"OpenBLAS {_CONFIG}" if EXACT else "plain loops (NumPy's OpenBLAS not found)"


if EXACT:
    import llvmlite.binding as ll

    ll.add_symbol("mobman_cblas_dgemv64", _ADDR[0])
    ll.add_symbol("mobman_cblas_ddot64", _ADDR[1])
    _i32, _i64, _f64, _p = types.int32, types.int64, types.float64, types.voidptr
    _dgemv = types.ExternalFunction(
        "mobman_cblas_dgemv64", types.void(_i32, _i32, _i64, _i64, _f64, _p, _i64, _p, _i64, _f64, _p, _i64)
    )
    _ddot = types.ExternalFunction("mobman_cblas_ddot64", types.float64(_i64, _p, _i64, _p, _i64))

    @numba.njit(cache=True, inline="always")
    def matvec(A, x, y):
        m, n = A.shape
        # matmul's matrix @ vector: cblas_dgemv(ColMajor, Trans, n, m, 1, A, n, x, 1, 0, y, 1)
        _dgemv(_COL_MAJOR, _TRANS, n, m, 1.0, A.ctypes, n, x.ctypes, 1, 0.0, y.ctypes, 1)

    @numba.njit(cache=True, inline="always")
    def vecmat(z, A, y):
        m, n = A.shape
        # matmul's vector @ matrix: cblas_dgemv(RowMajor, Trans, m, n, 1, A, n, z, 1, 0, y, 1)
        _dgemv(_ROW_MAJOR, _TRANS, m, n, 1.0, A.ctypes, n, z.ctypes, 1, 0.0, y.ctypes, 1)

    @numba.njit(cache=True, inline="always")
    def dot(a, b):
        # DOUBLE_dot: a double sum starting at 0 plus cblas_ddot
        return 0.0 + _ddot(a.shape[0], a.ctypes, 1, b.ctypes, 1)

else:

    @numba.njit(cache=True, inline="always")
    def matvec(A, x, y):
        for i in range(A.shape[0]):
            acc = 0.0
            for j in range(A.shape[1]):
                acc += A[i, j] * x[j]
            y[i] = acc

    @numba.njit(cache=True, inline="always")
    def vecmat(z, A, y):
        for j in range(A.shape[1]):
            acc = 0.0
            for i in range(A.shape[0]):
                acc += z[i] * A[i, j]
            y[j] = acc

    @numba.njit(cache=True, inline="always")
    def dot(a, b):
        acc = 0.0
        for i in range(a.shape[0]):
            acc += a[i] * b[i]
        return acc
