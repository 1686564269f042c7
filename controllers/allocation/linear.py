"""Small dense linear algebra for the allocation kernels, in numba and without allocation."""

import numpy as np
from numba import njit


@njit(cache=True)
def solve_in_place(a: np.ndarray, b: np.ndarray, size: int) -> bool:
    """Solve A x = b for a `size`×`size` A (flat row-major, overwritten) by Gaussian elimination with partial
    pivoting; b (size) becomes x. Returns False (b then undefined) when A is singular to working precision."""
    scale = 0.0
    for i in range(size * size):
        scale = max(scale, abs(a[i]))
    if scale == 0.0:
        return False
    for k in range(size):
        pivot, best = k, abs(a[size * k + k])
        for r in range(k + 1, size):
            if abs(a[size * r + k]) > best:
                pivot, best = r, abs(a[size * r + k])
        if best <= 1e-14 * scale:
            return False
        if pivot != k:
            for c in range(size):
                a[size * k + c], a[size * pivot + c] = a[size * pivot + c], a[size * k + c]
            b[k], b[pivot] = b[pivot], b[k]
        for r in range(k + 1, size):
            factor = a[size * r + k] / a[size * k + k]
            if factor != 0.0:
                for c in range(k, size):
                    a[size * r + c] -= factor * a[size * k + c]
                b[r] -= factor * b[k]
    for k in range(size - 1, -1, -1):
        acc = b[k]
        for c in range(k + 1, size):
            acc -= a[size * k + c] * b[c]
        b[k] = acc / a[size * k + k]
    return True


@njit(cache=True)
def minimum_norm_thrust(matrix: np.ndarray, scales: np.ndarray, wrench: np.ndarray, thrust_out: np.ndarray,
                        scratch: np.ndarray) -> bool:
    """The thrusts λ of least Σλᵢ² with B diag(scales) λ = wrench: λ = D Bᵀ (B D² Bᵀ)⁻¹ wrench, D = diag(scales)
    (B 6×N flat row-major, N = len(thrust_out); scratch: 42 floats). False when B D has rank < 6."""
    n = thrust_out.shape[0]
    gram = scratch[0:36]
    y = scratch[36:42]
    for r in range(6):
        y[r] = wrench[r]
        for c in range(6):
            acc = 0.0
            for k in range(n):
                acc += matrix[n * r + k] * scales[k] * scales[k] * matrix[n * c + k]
            gram[6 * r + c] = acc
    if not solve_in_place(gram, y, 6):
        return False
    for k in range(n):
        acc = 0.0
        for r in range(6):
            acc += matrix[n * r + k] * y[r]
        thrust_out[k] = scales[k] * acc
    return True
