"""Small matrix products and an inverse in one fixed order: the same bits on every x86-64 CPU.

NumPy's ``A @ x``, ``np.dot`` and ``np.linalg`` go to OpenBLAS/LAPACK, which picks its kernel at run time from
the CPU (Haswell, SkylakeX, ...); each kernel sums in an order of its own and with or without fused
multiply-adds, so the last bit of a product depends on the machine, and the closed loop amplifies that bit
into different runs. Everything on the loop's path (the reduction's kernels, the laws, the plants'
measurements, the nominal model's build) uses these instead: plain loops, compiled by numba without
``fastmath``, so LLVM may neither reassociate the sums nor contract a multiply and an add into an FMA. Every
sum starts at 0.0 and adds its terms in index order, the order a plain Python loop over the same terms has
(the tests' references are such loops, written independently).

    dot(a, b)              a . b                a, b (n,)                     returns a float
    matvec(A, x, y)        y = A x              A (m, n), x (n,), y (m,)
    vecmat(z, A, y)        y = z^T A = A^T z    z (m,), A (m, n), y (n,)
    matmul(A, B, C)        C = A B              A (m, k), B (k, n), C (m, n)
    matmul_t(A, B, C)      C = A B^T            A (m, k), B (n, k), C (m, n)
    spd_inverse(A, out)    out = A^-1           A (n, n) symmetric positive definite; False if it is not

Outputs must not alias inputs. The functions are numba kernels: kernels inline them, and plain Python calls
them too (for setup code, with float64 arrays).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["dot", "matmul", "matmul_t", "matvec", "spd_inverse", "vecmat"]


@numba.njit(cache=True, inline="always")
def dot(a, b):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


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


@numba.njit(cache=True)
def matmul(A, B, C):
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            C[i, j] = acc


@numba.njit(cache=True)
def matmul_t(A, B, C):
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[j, k]
            C[i, j] = acc


@numba.njit(cache=True)
def spd_inverse(A, out):
    """Inverse of a small symmetric positive definite matrix by Cholesky, ``A = Lc Lc^T``; returns False (and
    leaves ``out`` unspecified) where a pivot is not positive."""
    n = A.shape[0]
    Lc = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if not d > 0.0:
            return False
        Lc[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = acc / Lc[j, j]
    # inverse of the lower factor, then A^-1 = Lc^-T Lc^-1
    Li = np.zeros((n, n))
    for i in range(n):
        Li[i, i] = 1.0 / Lc[i, i]
        for j in range(i):
            acc = 0.0
            for k in range(j, i):
                acc -= Lc[i, k] * Li[k, j]
            Li[i, j] = acc / Lc[i, i]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(max(i, j), n):
                acc += Li[k, i] * Li[k, j]
            out[i, j] = acc
    return True
