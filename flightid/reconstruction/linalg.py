"""Small dense linear algebra for the compiled filter (matrices of at most 23 x 23).

Written with loops rather than np.linalg or array expressions: numba compiles these in a
fraction of the time its BLAS/LAPACK wrappers take on a fresh cache, and at this size they
are as fast.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def axpy(x, a, y):
    """x + a * y for vectors."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = x[i] + a * y[i]
    return out


@njit(cache=True)
def mm(A, B):
    """A @ B (zero entries of A skipped: the Jacobians are sparse)."""
    n, m = A.shape
    c = B.shape[1]
    C = np.zeros((n, c))
    for i in range(n):
        for k in range(m):
            a = A[i, k]
            if a != 0.0:
                for j in range(c):
                    C[i, j] += a * B[k, j]
    return C


@njit(cache=True)
def mmt(A, B):
    """A @ B.T (the same sums, in the same order, as :func:`mm` of the transpose)."""
    return mm(A, np.ascontiguousarray(B.T))


@njit(cache=True)
def cholesky(A):
    """Lower Cholesky factor of a symmetric positive definite matrix; a zero factor when A is
    not positive definite."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return np.zeros((n, n))
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / L[j, j]
    return L


#: ``transposed`` of :func:`_triangular` as numpy booleans: numba compiles a function once per
#: value of a literal True or False passed from compiled code, once for every np.bool_.
_FORWARD, _BACKWARD = np.bool_(False), np.bool_(True)


@njit(cache=True)
def _triangular(L, B, transposed):
    """L^-1 B, or L^-T B with ``transposed``, for a lower-triangular L (columns of B solved
    together): forward substitution down L's rows, or back substitution up its columns."""
    n, c = B.shape
    X = np.empty((n, c))
    for step in range(n):
        i = n - 1 - step if transposed else step
        lo, hi = (i + 1, n) if transposed else (0, i)
        for j in range(c):
            v = B[i, j]
            for k in range(lo, hi):
                v -= (L[k, i] if transposed else L[i, k]) * X[k, j]
            X[i, j] = v / L[i, i]
    return X


@njit(cache=True)
def forward(L, B):
    """L^-1 B for a lower-triangular L."""
    return _triangular(L, B, _FORWARD)


@njit(cache=True)
def backward(L, B):
    """L^-T B for a lower-triangular L."""
    return _triangular(L, B, _BACKWARD)
