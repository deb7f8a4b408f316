"""The creature build's linear algebra in numpy's elementwise operations, the same bits on every CPU.

A flight starts from the creature's masses, inertias and drag triangles, and it is chaotic: one
last bit of an inertia grows into another flight within seconds (flight/portable_math.py). numpy's
@, dot, matmul and linalg hand float matrices to OpenBLAS and LAPACK, whose kernels sum in an order
that depends on the CPU and the shapes: measured, OpenBLAS's AVX-512 (SkylakeX) kernels built a
paper creature that differed in the last bits of nearly every array from its Haswell and Prescott
kernels', and three recorded flights failed. Here every product is a multiply and every sum runs
in an order written down: the terms of a short sum (a vector's 3 components) first to last, and
a long one (over triangles) by numpy's add.reduce, whose pairwise order does not depend on the CPU.
+, −, ×, ÷ and √ are defined by IEEE 754 to the bit, and numpy's SIMD paths of them are exact.
tests/engine/test_portable_build.py builds creatures down this machine's other code paths.
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

_JACOBI_SWEEPS = 50  # a 3×3 matrix converges in under 10 (quadratically, once the off-diagonal is small)


def dot(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Σₖ aₖbₖ over the last axis (broadcast), the products added first to last: a vector's length
    squared, or the component of each row along an axis."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    total: NDArray[np.float64] = a[..., 0] * b[..., 0]
    for k in range(1, max(a.shape[-1], b.shape[-1])):
        total = total + a[..., k] * b[..., k]
    return total


def norm(vectors: ArrayLike) -> NDArray[np.float64]:
    """Length over the last axis: √(x² + y² + z²)."""
    vectors = np.asarray(vectors, dtype=float)
    length: NDArray[np.float64] = np.sqrt(dot(vectors, vectors))
    return length


def matmul(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """a @ b for a short inner dimension (3): a (k,), (n, k) or (..., k) rows, b (k,) or (k, m);
    Σₖ a[..., k] b[k] with the k terms added first to last."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if b.ndim == 1:
        return dot(a, b)
    total: NDArray[np.float64] = a[..., 0, None] * b[0]
    for k in range(1, b.shape[0]):
        total = total + a[..., k, None] * b[k]
    return total


def weighted_sum(weights: ArrayLike, rows: ArrayLike) -> NDArray[np.float64]:
    """Σₜ wₜ rowₜ (weights (T,), rows (T, n)): `weights @ rows` for many rows, each column summed alone."""
    weights, rows = np.asarray(weights, dtype=float), np.asarray(rows, dtype=float)
    return np.array([_long_sum(weights * rows[:, j]) for j in range(rows.shape[1])])


def sum_of_outer_products(x: ArrayLike, y: ArrayLike) -> NDArray[np.float64]:
    """Σₜ xₜ yₜᵀ (x (T, n), y (T, m)): `x.T @ y` for many rows, each entry summed alone."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return np.array([[_long_sum(x[:, i] * y[:, j]) for j in range(y.shape[1])] for i in range(x.shape[1])])


def _long_sum(terms: NDArray[np.float64]) -> float:
    """The sum of a contiguous 1-D array by numpy's pairwise summation (blocks of 8 partial sums,
    halved recursively): a fixed order, whichever SIMD extensions the CPU has."""
    return float(np.add.reduce(np.ascontiguousarray(terms, dtype=float)))


def quadratic_form(matrix: ArrayLike, axis: ArrayLike) -> float:
    """aᵀ M a: a 3×3 inertia's moment about a unit axis."""
    return float(dot(axis, matmul(matrix, axis)))


def symmetric_eigen(matrix: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eigenvalues (ascending) and unit eigenvectors (columns, in that order) of a symmetric 3×3
    matrix, as np.linalg.eigh gives them (up to rounding and each vector's sign): the cyclic Jacobi
    iteration (Numerical Recipes' jacobi) in Python floats, instead of LAPACK's."""
    a = [[float(x) for x in row] for row in np.asarray(matrix, dtype=float).reshape(3, 3)]
    vectors = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    diagonal = [a[i][i] for i in range(3)]
    start, shift = list(diagonal), [0.0, 0.0, 0.0]  # the diagonal is updated once a sweep, as NR does
    for sweep in range(_JACOBI_SWEEPS):
        off_diagonal = abs(a[0][1]) + abs(a[0][2]) + abs(a[1][2])
        if off_diagonal == 0.0:
            break
        threshold = 0.2 * off_diagonal / 9.0 if sweep < 3 else 0.0
        for p, q in ((0, 1), (0, 2), (1, 2)):
            g = 100.0 * abs(a[p][q])
            if sweep > 3 and abs(diagonal[p]) + g == abs(diagonal[p]) and abs(diagonal[q]) + g == abs(diagonal[q]):
                a[p][q] = 0.0  # below the diagonal's last bit: rotating would change nothing
            elif abs(a[p][q]) > threshold:
                _rotate(a, vectors, diagonal, shift, p, q)
        for i in range(3):
            start[i] += shift[i]
            diagonal[i], shift[i] = start[i], 0.0
    order = sorted(range(3), key=diagonal.__getitem__)
    values = np.array([diagonal[i] for i in order])
    columns = np.array([[vectors[row][i] for i in order] for row in range(3)])
    return values, columns


def _rotate(a: list[list[float]], vectors: list[list[float]], diagonal: list[float], shift: list[float],
            p: int, q: int) -> None:
    """One Jacobi rotation, zeroing a[p][q] (upper triangle kept) and turning the eigenvectors with it."""
    g = 100.0 * abs(a[p][q])
    h = diagonal[q] - diagonal[p]
    if abs(h) + g == abs(h):
        t = a[p][q] / h
    else:
        theta = 0.5 * h / a[p][q]
        t = 1.0 / (abs(theta) + math.sqrt(1.0 + theta * theta))
        if theta < 0.0:
            t = -t
    c = 1.0 / math.sqrt(1.0 + t * t)
    s = t * c
    tau = s / (1.0 + c)
    h = t * a[p][q]
    shift[p] -= h
    shift[q] += h
    diagonal[p] -= h
    diagonal[q] += h
    a[p][q] = 0.0

    def turn(m: list[list[float]], i: int, j: int, k: int, l: int) -> None:
        g, h = m[i][j], m[k][l]
        m[i][j] = g - s * (h + g * tau)
        m[k][l] = h + s * (g - h * tau)

    for j in range(3):
        if j < p:
            turn(a, j, p, j, q)
        elif p < j < q:
            turn(a, p, j, j, q)
        elif j > q:
            turn(a, p, j, q, j)
        turn(vectors, j, p, j, q)
