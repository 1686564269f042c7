"""A bounded least-squares solver for small problems, in numba and without allocation, for the allocation kernels:

    min ‖A x − b‖²   subject to   lo ≤ x ≤ hi        (A m×n with m ≥ n, flat row-major; bounds may be ±inf)

A primal active-set method (Nocedal & Wright, Numerical Optimization, §16.5): from the clipped unconstrained
solution, solve the least-squares problem on the free variables (Householder QR, never the normal equations),
step towards it until a bound blocks, and free the bound variable whose multiplier has the wrong sign until none
has. For a full-rank A the minimiser is unique; tests/test_constrained.py checks it against scipy's
`lsq_linear(method="bvls")` on 10,000 random 6×6 problems and on random tall ones to 1e-9. (A redundant vehicle's
6×N problem is made tall by its caller: rows √ε·I that pick the least-norm minimiser.)

Variables marked `fixed` (status 2 on entry, e.g. a lost rotor's thrust) keep the value of x on entry.
"""

import math

import numpy as np
from numba import njit

#: Scratch floats the solver needs for a 6×6 problem (the caller hands them over: kernels do not allocate).
SCRATCH = 72
MAX_ITERATIONS = 60


def scratch_size(rows: int, unknowns: int) -> int:
    """Scratch floats for an m×n problem: the free columns (m n), two m-vectors and four n-vectors."""
    return rows * unknowns + 2 * rows + 4 * unknowns
FREE, AT_LOWER, AT_UPPER, FIXED = 0, -1, 1, 2


@njit(cache=True)
def _least_squares_on_free(a, b, x, status, scratch, z):
    """z[i] for the free i: argmin ‖A_F z_F − (b − A_W x_W)‖ by Householder QR (scratch: m n + m + 2 n floats,
    m = len(b), n = len(x)). Returns the number of free variables."""
    m, n = b.shape[0], x.shape[0]
    q = scratch[0:m * n]  # the free columns, column-major: q[m k + r]
    y = scratch[m * n:m * n + m]
    diagonal = scratch[m * n + m:m * n + m + n]
    count = 0
    for r in range(m):
        acc = b[r]
        for c in range(n):
            if status[c] != FREE:
                acc -= a[n * r + c] * x[c]
        y[r] = acc
    for c in range(n):
        if status[c] == FREE:
            for r in range(m):
                q[m * count + r] = a[n * r + c]
            count += 1
    for k in range(count):
        norm = 0.0
        for r in range(k, m):
            norm += q[m * k + r] ** 2
        norm = math.sqrt(norm)
        if norm == 0.0:
            diagonal[k] = 0.0
            continue
        alpha = -norm if q[m * k + k] >= 0.0 else norm
        q[m * k + k] -= alpha  # v = x − α e₁, kept in place of the column
        vv = 0.0
        for r in range(k, m):
            vv += q[m * k + r] ** 2
        diagonal[k] = alpha
        for j in range(k + 1, count):
            dot = 0.0
            for r in range(k, m):
                dot += q[m * k + r] * q[m * j + r]
            scale = 2.0 * dot / vv
            for r in range(k, m):
                q[m * j + r] -= scale * q[m * k + r]
        dot = 0.0
        for r in range(k, m):
            dot += q[m * k + r] * y[r]
        scale = 2.0 * dot / vv
        for r in range(k, m):
            y[r] -= scale * q[m * k + r]
    solution = scratch[m * n + m + n:m * n + m + 2 * n]
    for k in range(count - 1, -1, -1):
        acc = y[k]
        for j in range(k + 1, count):
            acc -= q[m * j + k] * solution[j]
        solution[k] = acc / diagonal[k] if diagonal[k] != 0.0 else 0.0
    k = 0
    for c in range(n):
        if status[c] == FREE:
            z[c] = solution[k]
            k += 1
    return count


@njit(cache=True)
def bounded_least_squares(a, b, lo, hi, x, status, scratch):
    """Solve in place: x (n) holds the fixed variables' values on entry and the minimiser on return; status (n)
    marks fixed variables with 2.0 (others are set here; floats, so that a kernel can keep them in its scratch).
    a: m×n flat row-major, b: m, scratch: `scratch_size(m, n)`. Returns the active-set iterations used: 0 when the
    unconstrained minimiser is feasible, MAX_ITERATIONS + 1 when it stopped without meeting the optimality test
    (x is then feasible but not optimal)."""
    m, n = b.shape[0], x.shape[0]
    base = m * n + m + 2 * n
    z = scratch[base:base + n]
    gradient = scratch[base + n:base + 2 * n]
    residual = scratch[base + 2 * n:base + 2 * n + m]
    for i in range(n):
        if status[i] != FIXED:
            status[i] = FREE
    _least_squares_on_free(a, b, x, status, scratch, z)
    scale = 0.0
    for i in range(m * n):
        scale = max(scale, abs(a[i]))
    norm_b = 0.0
    for i in range(m):
        norm_b = max(norm_b, abs(b[i]))
    tolerance = 1e-13 * scale * (scale + norm_b)
    clipped = False
    for i in range(n):
        if status[i] == FREE:
            if z[i] <= lo[i]:
                x[i], status[i], clipped = lo[i], AT_LOWER, True
            elif z[i] >= hi[i]:
                x[i], status[i], clipped = hi[i], AT_UPPER, True
            else:
                x[i] = z[i]
    if not clipped:
        return 0
    for iteration in range(MAX_ITERATIONS):
        _least_squares_on_free(a, b, x, status, scratch, z)
        step = 1.0
        blocking = -1
        for i in range(n):
            if status[i] != FREE:
                continue
            delta = z[i] - x[i]
            if z[i] < lo[i] and delta < 0.0:
                ratio = (lo[i] - x[i]) / delta
                if ratio < step:
                    step, blocking = ratio, i
            elif z[i] > hi[i] and delta > 0.0:
                ratio = (hi[i] - x[i]) / delta
                if ratio < step:
                    step, blocking = ratio, i
        for i in range(n):
            if status[i] == FREE:
                x[i] += step * (z[i] - x[i])
        if blocking >= 0:
            if z[blocking] < lo[blocking]:
                x[blocking], status[blocking] = lo[blocking], AT_LOWER
            else:
                x[blocking], status[blocking] = hi[blocking], AT_UPPER
            continue
        # x minimises over the free variables: check the bound ones' multipliers (gradient Aᵀ(Ax − b)).
        for r in range(m):
            acc = -b[r]
            for c in range(n):
                acc += a[n * r + c] * x[c]
            residual[r] = acc
        worst, worst_violation = -1, tolerance
        for c in range(n):
            acc = 0.0
            for r in range(m):
                acc += a[n * r + c] * residual[r]
            gradient[c] = acc
            violation = -acc if status[c] == AT_LOWER else (acc if status[c] == AT_UPPER else 0.0)
            if violation > worst_violation:
                worst, worst_violation = c, violation
        if worst < 0:
            return iteration + 1
        status[worst] = FREE
    return MAX_ITERATIONS + 1


def solve(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser of ‖A x − b‖² over lo ≤ x ≤ hi for an m×n A with m ≥ n (a convenience for tests and
    scripts)."""
    a = np.asarray(a, dtype=np.float64)
    rows, unknowns = a.shape
    x, status, scratch = np.zeros(unknowns), np.zeros(unknowns), np.empty(scratch_size(rows, unknowns))
    bounded_least_squares(np.ascontiguousarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64),
                          np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64), x, status, scratch)
    return x
