"""Linear algebra written out entry by entry, so that it can be emitted as straight-line C."""

from __future__ import annotations

import sympy as sp


def cholesky_solve(matrix: sp.Matrix, rhs: sp.Matrix) -> sp.Matrix:
    """Solve ``matrix * x = rhs`` for a symmetric positive definite ``matrix``.

    Unrolled Cholesky factorisation L L' followed by forward and back substitution. Entries
    that are identically zero (the block-diagonal HROM mass matrix has many) drop out at once.
    """
    n = matrix.shape[0]
    low = sp.zeros(n, n)
    for j in range(n):
        diag = matrix[j, j] - sum((low[j, k] ** 2 for k in range(j)), sp.S.Zero)
        low[j, j] = sp.sqrt(diag)
        for i in range(j + 1, n):
            off = matrix[i, j] - sum((low[i, k] * low[j, k] for k in range(j)), sp.S.Zero)
            low[i, j] = off / low[j, j]
    y = sp.zeros(n, 1)
    for i in range(n):
        y[i] = (rhs[i] - sum((low[i, k] * y[k] for k in range(i)), sp.S.Zero)) / low[i, i]
    x = sp.zeros(n, 1)
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((low[k, i] * x[k] for k in range(i + 1, n)), sp.S.Zero)) / low[i, i]
    return x
