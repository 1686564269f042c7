"""Adaptive control allocation of the thesis (docs/equations.md): λ = (B⁺ + Θ̂) W_des, Θ̂̇ = δ Bᵀ ξ W_desᵀ, Θ̂(0) = 0.

With the true effectiveness Λ, Θ* = (Λ⁻¹ − I)B⁺ (so BΛ(B⁺ + Θ*) = BB⁺ = I: B⁺ = B⁻¹ for six rotors, the
pseudo-inverse for more) and Θ̃ = Θ̂ − Θ*, V = V₀ + (1/2δ) tr(Θ̃ᵀΛΘ̃) is non-increasing for a constant fault.
Read-out of the effectiveness: Λ̂ᵢ = (B⁺B)ᵢᵢ / ((B⁺ + Θ̂)B)ᵢᵢ (the numerator is 1 for six rotors).
Θ̂ is N×6, kept flat and row-major: row i is rotor i's.
"""

import numpy as np
from numba import njit

from ..kernel import KernelSpec, section
from .base import GAIN, INVERSE, LEVERAGE, MATRIX, GainAdaptiveAllocator


@njit(cache=True)
def adaptive_allocate(
    allocation_matrix: np.ndarray,
    allocation_inverse: np.ndarray,
    leverage: np.ndarray,
    theta: np.ndarray,
    wrench_desired: np.ndarray,
    adaptation_signal: np.ndarray,
    rate: float,
    thrust_out: np.ndarray,
    estimate_out: np.ndarray,
) -> None:
    """λ = (B⁺ + Θ̂)W_des and Λ̂ from the current Θ̂, then Θ̂ += rate · Bᵀξ W_desᵀ (rate = δ·dt, explicit Euler).
    B (6×N), B⁺ and Θ̂ (N×6) are flat row-major arrays (views, not reshapes: a kernel pays for each reshape);
    N = len(thrust_out)."""
    n = thrust_out.shape[0]
    for i in range(n):
        acc = 0.0
        diagonal = 0.0
        for j in range(6):
            acc += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * wrench_desired[j]
            diagonal += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * allocation_matrix[n * j + i]
        thrust_out[i] = acc
        estimate_out[i] = leverage[i] / diagonal
    for i in range(n):
        b_xi = 0.0
        for j in range(6):
            b_xi += allocation_matrix[n * j + i] * adaptation_signal[j]
        scaled = rate * b_xi
        for j in range(6):
            theta[6 * i + j] += scaled * wrench_desired[j]


@njit(cache=True)
def parameter_error_energy(
    theta: np.ndarray, allocation_inverse: np.ndarray, effectiveness: np.ndarray, gain: float
) -> float:
    """(1/2δ) tr(Θ̃ᵀΛΘ̃) with Θ̃ = Θ̂ − (Λ⁻¹ − I)B⁺: the adaptive part of the full Lyapunov function.

    Needs the true Λ (known in simulation only); infinite when a rotor is lost (Λᵢ = 0). Θ̂ and B⁺ flat
    row-major (N×6).
    """
    total = 0.0
    for i in range(effectiveness.shape[0]):
        if effectiveness[i] <= 0.0:
            return np.inf
        scale = 1.0 / effectiveness[i] - 1.0
        row = 0.0
        for j in range(6):
            row += (theta[6 * i + j] - scale * allocation_inverse[6 * i + j]) ** 2
        total += effectiveness[i] * row
    return total / (2.0 * gain)


@njit(cache=True, _nrt=False)
def adaptive_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel. p: `GAIN_ROW` (B, B⁺, diag(B⁺B), δ); state = Θ̂ (N×6, row-major)."""
    adaptive_allocate(section(p, MATRIX), section(p, INVERSE), section(p, LEVERAGE), state, wrench_desired,
                      adaptation_signal, section(p, GAIN)[0] * dt, thrust_out, estimate_out)


@njit(cache=True, _nrt=False)
def adaptive_energy(p: np.ndarray, state: np.ndarray, effectiveness: np.ndarray) -> float:
    """(1/2δ) tr(Θ̃ᵀΛΘ̃) for the kernel's parameters and state."""
    return parameter_error_energy(state, section(p, INVERSE), effectiveness, section(p, GAIN)[0])


class AdaptiveAllocator(GainAdaptiveAllocator):
    """The thesis's adaptive allocation with gain δ > 0 (units: 1/(N² s) per unit of ξ; scales with |W_des|²)."""

    name = "adaptive"

    def __init__(self, allocation_matrix: np.ndarray, gain: float, weights: np.ndarray | None = None) -> None:
        super().__init__(allocation_matrix, gain, weights)
        self.theta = np.zeros((self.rotor_count, 6))
        self._leverage = self.row.view(self.kernel_parameters(), "leverage").copy()
        self._theta_view = self.theta.reshape(-1)
        self._theta_view.flags.writeable = False

    def reset(self) -> None:
        """Θ̂ = 0."""
        self.theta[:] = 0.0

    def allocate(
        self,
        wrench_desired: np.ndarray,
        adaptation_signal: np.ndarray,
        dt: float,
        thrust_out: np.ndarray,
        estimate_out: np.ndarray,
    ) -> None:
        """λ = (B⁺ + Θ̂)W_des with the Θ̂ of this instant; then Θ̂ advances by dt (s)."""
        adaptive_allocate(
            self.allocation_matrix.ravel(), self.allocation_inverse.ravel(), self._leverage, self.theta.reshape(-1),
            wrench_desired, adaptation_signal, self.gain * dt, thrust_out, estimate_out,
        )

    def internal_state(self) -> np.ndarray:
        """Θ̂ flattened row-major (6N values)."""
        return self._theta_view

    def kernel(self) -> KernelSpec:
        """The batched engine's kernels, parameters [B, B⁺, diag(B⁺B), δ] and initial state Θ̂ = 0."""
        return KernelSpec(adaptive_kernel, self.kernel_parameters(), np.zeros(6 * self.rotor_count),
                          adaptive_energy)

    def parameter_error_energy(self, effectiveness: np.ndarray) -> float:
        """(1/2δ) tr(Θ̃ᵀΛΘ̃) for the true effectiveness Λ."""
        return parameter_error_energy(self.theta.ravel(), self.allocation_inverse.ravel(), effectiveness, self.gain)
