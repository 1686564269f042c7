"""Diagonal adaptive allocation: the thesis's proof with N parameters instead of 6N, which estimates Λ itself.

    λ₀ = B⁺ W_des,   λ = (1 + d̂) ⊙ λ₀,   d̂̇ = δ λ₀ ⊙ (Bᵀ ξ),   d̂(0) = 0,   Λ̂ᵢ = 1 / (1 + d̂ᵢ).

With the ideal d*ᵢ = 1/Λᵢ − 1 (so Λᵢ(1 + d*ᵢ) = 1), W_act − W_des = BΛ diag(λ₀)(d̂ − d*), and
V = V₀ + (1/2δ) Σ Λᵢ (d̂ᵢ − d*ᵢ)² is non-increasing for a constant fault, as for the full law. Under persistent
excitation (every rotor's nominal thrust varying) d̂ → d*, so Λ̂ → Λ: the allocator diagnoses as well as it
compensates (docs/equations.md).
"""

import numpy as np
from numba import njit

from ..kernel import section
from .base import GAIN, INVERSE, MATRIX, GainAdaptiveAllocator, KernelAllocator


@njit(cache=True, _nrt=False)
def diagonal_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel. p: `GAIN_ROW` (B, B⁺, diag(B⁺B), δ); state = d̂ (N). Writes λ and Λ̂ of the
    current d̂, then advances d̂ by dt (explicit Euler)."""
    matrix, inverse = section(p, MATRIX), section(p, INVERSE)
    rate = section(p, GAIN)[0] * dt
    n = thrust_out.shape[0]
    for i in range(n):
        nominal = 0.0
        b_xi = 0.0
        for j in range(6):
            nominal += inverse[6 * i + j] * wrench_desired[j]
            b_xi += matrix[n * j + i] * adaptation_signal[j]
        thrust_out[i] = (1.0 + state[i]) * nominal
        estimate_out[i] = 1.0 / (1.0 + state[i])
        state[i] += rate * nominal * b_xi


@njit(cache=True, _nrt=False)
def diagonal_energy(p: np.ndarray, state: np.ndarray, effectiveness: np.ndarray) -> float:
    """(1/2δ) Σ Λᵢ (d̂ᵢ − (1/Λᵢ − 1))²: the adaptive part of V (infinite when a rotor is lost)."""
    total = 0.0
    for i in range(effectiveness.shape[0]):
        if effectiveness[i] <= 0.0:
            return np.inf
        error = state[i] - (1.0 / effectiveness[i] - 1.0)
        total += effectiveness[i] * error * error
    return total / (2.0 * section(p, GAIN)[0])


class DiagonalAdaptiveAllocator(KernelAllocator, GainAdaptiveAllocator):
    """Diagonal adaptive allocation with gain δ > 0 (same units as the full law's); its state is d̂ (N)."""

    name = "diagonal"
    function = diagonal_kernel
    energy = diagonal_energy

    def __init__(self, allocation_matrix: np.ndarray, gain: float) -> None:
        GainAdaptiveAllocator.__init__(self, allocation_matrix, gain)
        self._use(self.kernel_parameters(), np.zeros(self.rotor_count))
        self.correction = self.state  # d̂
