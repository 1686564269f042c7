"""Diagonal adaptive allocation: the thesis's proof with 6 parameters instead of 36, which estimates Λ itself.

    λ₀ = B⁻¹ W_des,   λ = (1 + d̂) ⊙ λ₀,   d̂̇ = δ λ₀ ⊙ (Bᵀ ξ),   d̂(0) = 0,   Λ̂ᵢ = 1 / (1 + d̂ᵢ).

With the ideal d*ᵢ = 1/Λᵢ − 1 (so Λᵢ(1 + d*ᵢ) = 1), W_act − W_des = BΛ diag(λ₀)(d̂ − d*), and
V = V₀ + (1/2δ) Σ Λᵢ (d̂ᵢ − d*ᵢ)² is non-increasing for a constant fault, as for the full law. Under persistent
excitation (every rotor's nominal thrust varying) d̂ → d*, so Λ̂ → Λ: the allocator diagnoses as well as it
compensates (docs/equations.md).
"""

import numpy as np
from numba import njit

from .base import GainAdaptiveAllocator, KernelAllocator


@njit(cache=True)
def diagonal_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel. p = [B (36), B⁻¹ (36), δ] (row-major); state = d̂ (6). Writes λ and Λ̂ of the
    current d̂, then advances d̂ by dt (explicit Euler)."""
    rate = p[72] * dt
    for i in range(6):
        nominal = 0.0
        b_xi = 0.0
        for j in range(6):
            nominal += p[36 + 6 * i + j] * wrench_desired[j]
            b_xi += p[6 * j + i] * adaptation_signal[j]
        thrust_out[i] = (1.0 + state[i]) * nominal
        estimate_out[i] = 1.0 / (1.0 + state[i])
        state[i] += rate * nominal * b_xi


@njit(cache=True)
def diagonal_energy(p: np.ndarray, state: np.ndarray, effectiveness: np.ndarray) -> float:
    """(1/2δ) Σ Λᵢ (d̂ᵢ − (1/Λᵢ − 1))²: the adaptive part of V (infinite when a rotor is lost)."""
    total = 0.0
    for i in range(6):
        if effectiveness[i] <= 0.0:
            return np.inf
        error = state[i] - (1.0 / effectiveness[i] - 1.0)
        total += effectiveness[i] * error * error
    return total / (2.0 * p[72])


class DiagonalAdaptiveAllocator(KernelAllocator, GainAdaptiveAllocator):
    """Diagonal adaptive allocation with gain δ > 0 (same units as the full law's); its state is d̂ (6)."""

    name = "diagonal"
    function = diagonal_kernel
    energy = diagonal_energy

    def __init__(self, allocation_matrix: np.ndarray, gain: float) -> None:
        GainAdaptiveAllocator.__init__(self, allocation_matrix, gain)
        self._use(self.kernel_parameters(), np.zeros(6))
        self.correction = self.state  # d̂
