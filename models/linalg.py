"""Linear algebra written out entry by entry, so that it can be emitted as straight-line C."""

from __future__ import annotations

import sympy as sp


def cholesky_factor(matrix: sp.Matrix) -> sp.Matrix:
    """Lower-triangular L with L L' = ``matrix``, symmetric positive definite, unrolled.

    Entries that are identically zero (the block-diagonal HROM mass matrix has many) drop out.
    """
    n = matrix.shape[0]
    low = sp.zeros(n, n)
    for j in range(n):
        diag = matrix[j, j] - sum((low[j, k] ** 2 for k in range(j)), sp.S.Zero)
        low[j, j] = sp.sqrt(diag)
        for i in range(j + 1, n):
            off = matrix[i, j] - sum((low[i, k] * low[j, k] for k in range(j)), sp.S.Zero)
            low[i, j] = off / low[j, j]
    return low


def cholesky_solve(matrix: sp.Matrix, rhs: sp.Matrix) -> sp.Matrix:
    """Solve ``matrix * x = rhs`` for a symmetric positive definite ``matrix`` and an ``rhs`` of
    one or more columns: one unrolled Cholesky factorisation L L', then forward and back
    substitution column by column (the columns share the factor, and CSE shares it in the C)."""
    n = matrix.shape[0]
    low = cholesky_factor(matrix)
    out = sp.zeros(n, rhs.shape[1])
    for col in range(rhs.shape[1]):
        y = sp.zeros(n, 1)
        for i in range(n):
            y[i] = (rhs[i, col] - sum((low[i, k] * y[k] for k in range(i)), sp.S.Zero)) / low[i, i]
        x = sp.zeros(n, 1)
        for i in reversed(range(n)):
            x[i] = (y[i] - sum((low[k, i] * x[k] for k in range(i + 1, n)), sp.S.Zero)) / low[i, i]
        out[:, col] = x
    return out
