"""Adaptive control allocation of the thesis (docs/equations.md): λ = (B⁻¹ + Θ̂) W_des, Θ̂̇ = δ Bᵀ ξ W_desᵀ, Θ̂(0) = 0.

With the true effectiveness Λ, Θ* = (Λ⁻¹ − I)B⁻¹ and Θ̃ = Θ̂ − Θ*, V = V₀ + (1/2δ) tr(Θ̃ᵀΛΘ̃) is non-increasing
for a constant fault. Read-out of the effectiveness: Λ̂ᵢ = 1 / ((B⁻¹ + Θ̂)B)ᵢᵢ.
"""

import numpy as np
from numba import njit

from ..kernel import KernelSpec
from .base import GainAdaptiveAllocator


@njit(cache=True)
def adaptive_allocate(
    allocation_matrix: np.ndarray,
    allocation_inverse: np.ndarray,
    theta: np.ndarray,
    wrench_desired: np.ndarray,
    adaptation_signal: np.ndarray,
    rate: float,
    thrust_out: np.ndarray,
    estimate_out: np.ndarray,
) -> None:
    """λ = (B⁻¹ + Θ̂)W_des and Λ̂ from the current Θ̂, then Θ̂ += rate · Bᵀξ W_desᵀ (rate = δ·dt, explicit Euler).
    B, B⁻¹ and Θ̂ are flat row-major arrays of 36 (views, not 6×6 reshapes: a kernel pays for each reshape)."""
    for i in range(6):
        acc = 0.0
        diagonal = 0.0
        for j in range(6):
            acc += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * wrench_desired[j]
            diagonal += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * allocation_matrix[6 * j + i]
        thrust_out[i] = acc
        estimate_out[i] = 1.0 / diagonal
    for i in range(6):
        b_xi = 0.0
        for j in range(6):
            b_xi += allocation_matrix[6 * j + i] * adaptation_signal[j]
        scaled = rate * b_xi
        for j in range(6):
            theta[6 * i + j] += scaled * wrench_desired[j]


@njit(cache=True)
def parameter_error_energy(
    theta: np.ndarray, allocation_inverse: np.ndarray, effectiveness: np.ndarray, gain: float
) -> float:
    """(1/2δ) tr(Θ̃ᵀΛΘ̃) with Θ̃ = Θ̂ − (Λ⁻¹ − I)B⁻¹: the adaptive part of the full Lyapunov function.

    Needs the true Λ (known in simulation only); infinite when a rotor is lost (Λᵢ = 0). Θ̂ and B⁻¹ flat
    row-major (36).
    """
    total = 0.0
    for i in range(6):
        if effectiveness[i] <= 0.0:
            return np.inf
        scale = 1.0 / effectiveness[i] - 1.0
        row = 0.0
        for j in range(6):
            row += (theta[6 * i + j] - scale * allocation_inverse[6 * i + j]) ** 2
        total += effectiveness[i] * row
    return total / (2.0 * gain)


@njit(cache=True)
def adaptive_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel. p = [B (36), B⁻¹ (36), δ]; state = Θ̂ (36, row-major)."""
    adaptive_allocate(p[0:36], p[36:72], state, wrench_desired, adaptation_signal, p[72] * dt, thrust_out,
                      estimate_out)


@njit(cache=True)
def adaptive_energy(p: np.ndarray, state: np.ndarray, effectiveness: np.ndarray) -> float:
    """(1/2δ) tr(Θ̃ᵀΛΘ̃) for the kernel's parameters and state."""
    return parameter_error_energy(state, p[36:72], effectiveness, p[72])


class AdaptiveAllocator(GainAdaptiveAllocator):
    """The thesis's adaptive allocation with gain δ > 0 (units: 1/(N² s) per unit of ξ; scales with |W_des|²)."""

    name = "adaptive"

    def __init__(self, allocation_matrix: np.ndarray, gain: float) -> None:
        super().__init__(allocation_matrix, gain)
        self.theta = np.zeros((6, 6))
        self._theta_view = self.theta.reshape(36)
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
        """λ = (B⁻¹ + Θ̂)W_des with the Θ̂ of this instant; then Θ̂ advances by dt (s)."""
        adaptive_allocate(
            self.allocation_matrix.ravel(), self.allocation_inverse.ravel(), self.theta.reshape(36), wrench_desired,
            adaptation_signal, self.gain * dt, thrust_out, estimate_out,
        )

    def internal_state(self) -> np.ndarray:
        """Θ̂ flattened row-major (36 values)."""
        return self._theta_view

    def kernel(self) -> KernelSpec:
        """The batched engine's kernels, parameters [B, B⁻¹, δ] and initial state Θ̂ = 0."""
        return KernelSpec(adaptive_kernel, self.kernel_parameters(), np.zeros(36), adaptive_energy)

    def parameter_error_energy(self, effectiveness: np.ndarray) -> float:
        """(1/2δ) tr(Θ̃ᵀΛΘ̃) for the true effectiveness Λ."""
        return parameter_error_energy(self.theta.ravel(), self.allocation_inverse.ravel(), effectiveness, self.gain)
