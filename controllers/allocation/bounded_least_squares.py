"""A bounded least-squares solver for 6 unknowns, in numba and without allocation, for the allocation kernels:

    min ‖A x − b‖²   subject to   lo ≤ x ≤ hi        (A 6×6, flat row-major; bounds may be ±inf)

A primal active-set method (Nocedal & Wright, Numerical Optimization, §16.5): from the clipped unconstrained
solution, solve the least-squares problem on the free variables (Householder QR, never the normal equations),
step towards it until a bound blocks, and free the bound variable whose multiplier has the wrong sign until none
has. For a full-rank A the minimiser is unique; tests/test_constrained.py checks it against scipy's
`lsq_linear(method="bvls")` on 10,000 random problems to 1e-9.

Variables marked `fixed` (status 2 on entry, e.g. a lost rotor's thrust) keep the value of x on entry.
"""

import math

import numpy as np
from numba import njit

#: Scratch floats the solver needs (the caller hands them over: kernels do not allocate).
SCRATCH = 72
MAX_ITERATIONS = 60
FREE, AT_LOWER, AT_UPPER, FIXED = 0, -1, 1, 2


@njit(cache=True)
def _least_squares_on_free(a, b, x, status, scratch, z):
    """z[i] for the free i: argmin ‖A_F z_F − (b − A_W x_W)‖ by Householder QR (scratch: 36 + 6 + 6 floats).
    Returns the number of free variables."""
    q = scratch[0:36]  # the free columns, column-major: q[6 k + r]
    y = scratch[36:42]
    diagonal = scratch[42:48]
    count = 0
    for r in range(6):
        acc = b[r]
        for c in range(6):
            if status[c] != FREE:
                acc -= a[6 * r + c] * x[c]
        y[r] = acc
    for c in range(6):
        if status[c] == FREE:
            for r in range(6):
                q[6 * count + r] = a[6 * r + c]
            count += 1
    for k in range(count):
        norm = 0.0
        for r in range(k, 6):
            norm += q[6 * k + r] ** 2
        norm = math.sqrt(norm)
        if norm == 0.0:
            diagonal[k] = 0.0
            continue
        alpha = -norm if q[6 * k + k] >= 0.0 else norm
        q[6 * k + k] -= alpha  # v = x − α e₁, kept in place of the column
        vv = 0.0
        for r in range(k, 6):
            vv += q[6 * k + r] ** 2
        diagonal[k] = alpha
        for j in range(k + 1, count):
            dot = 0.0
            for r in range(k, 6):
                dot += q[6 * k + r] * q[6 * j + r]
            scale = 2.0 * dot / vv
            for r in range(k, 6):
                q[6 * j + r] -= scale * q[6 * k + r]
        dot = 0.0
        for r in range(k, 6):
            dot += q[6 * k + r] * y[r]
        scale = 2.0 * dot / vv
        for r in range(k, 6):
            y[r] -= scale * q[6 * k + r]
    solution = scratch[48:54]
    for k in range(count - 1, -1, -1):
        acc = y[k]
        for j in range(k + 1, count):
            acc -= q[6 * j + k] * solution[j]
        solution[k] = acc / diagonal[k] if diagonal[k] != 0.0 else 0.0
    k = 0
    for c in range(6):
        if status[c] == FREE:
            z[c] = solution[k]
            k += 1
    return count


@njit(cache=True)
def bounded_least_squares(a, b, lo, hi, x, status, scratch):
    """Solve in place: x (6) holds the fixed variables' values on entry and the minimiser on return; status (6)
    marks fixed variables with 2.0 (others are set here; floats, so that a kernel can keep them in its scratch).
    Returns the active-set iterations used: 0 when the unconstrained minimiser is feasible, MAX_ITERATIONS + 1 when
    it stopped without meeting the optimality test (x is then feasible but not optimal)."""
    z = scratch[54:60]
    gradient = scratch[60:66]
    residual = scratch[66:72]
    for i in range(6):
        if status[i] != FIXED:
            status[i] = FREE
    _least_squares_on_free(a, b, x, status, scratch, z)
    scale = 0.0
    for i in range(36):
        scale = max(scale, abs(a[i]))
    norm_b = 0.0
    for i in range(6):
        norm_b = max(norm_b, abs(b[i]))
    tolerance = 1e-13 * scale * (scale + norm_b)
    clipped = False
    for i in range(6):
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
        for i in range(6):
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
        for i in range(6):
            if status[i] == FREE:
                x[i] += step * (z[i] - x[i])
        if blocking >= 0:
            if z[blocking] < lo[blocking]:
                x[blocking], status[blocking] = lo[blocking], AT_LOWER
            else:
                x[blocking], status[blocking] = hi[blocking], AT_UPPER
            continue
        # x minimises over the free variables: check the bound ones' multipliers (gradient Aᵀ(Ax − b)).
        for r in range(6):
            acc = -b[r]
            for c in range(6):
                acc += a[6 * r + c] * x[c]
            residual[r] = acc
        worst, worst_violation = -1, tolerance
        for c in range(6):
            acc = 0.0
            for r in range(6):
                acc += a[6 * r + c] * residual[r]
            gradient[c] = acc
            violation = -acc if status[c] == AT_LOWER else (acc if status[c] == AT_UPPER else 0.0)
            if violation > worst_violation:
                worst, worst_violation = c, violation
        if worst < 0:
            return iteration + 1
        status[worst] = FREE
    return MAX_ITERATIONS + 1


def solve(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser of ‖A x − b‖² over lo ≤ x ≤ hi for a 6×6 A (a convenience for tests and scripts)."""
    x, status, scratch = np.zeros(6), np.zeros(6), np.empty(SCRATCH)
    bounded_least_squares(np.ascontiguousarray(a, dtype=np.float64).ravel(), np.asarray(b, dtype=np.float64),
                          np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64), x, status, scratch)
    return x
