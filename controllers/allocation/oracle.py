"""Oracle allocation λ = (BΛ)⁻¹ W_des with the true effectiveness Λ: the best any allocator can do."""

import numpy as np
from numba import njit

from ..kernel import KernelSpec
from .base import ObservesEffectiveness, StatelessAllocator, no_energy

#: The smallest effectiveness the oracle divides by (a lost rotor cannot be inverted; its command becomes large).
SMALLEST_DIVISOR = 1e-6


@njit(cache=True)
def oracle_thrust(
    allocation_inverse: np.ndarray, effectiveness: np.ndarray, wrench_desired: np.ndarray, thrust_out: np.ndarray
) -> None:
    """λᵢ = (B⁻¹ W_des)ᵢ / Λᵢ."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += allocation_inverse[i, j] * wrench_desired[j]
        thrust_out[i] = acc / max(effectiveness[i], SMALLEST_DIVISOR)


@njit(cache=True)
def oracle_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: λ = Λ⁻¹B⁻¹W_des with the true Λ. p = B⁻¹ (36, row-major)."""
    oracle_thrust(p[0:36].reshape((6, 6)), effectiveness, wrench_desired, thrust_out)
    for i in range(6):
        estimate_out[i] = effectiveness[i]


class OracleAllocator(ObservesEffectiveness, StatelessAllocator):
    """Knows the true effectiveness: reads the live array of Λ (6) that the simulation injects into the physics,
    handed to it with `observe_effectiveness` (every simulation does so for an allocator that `knows_effectiveness`);
    until then Λ = 1."""

    name = "oracle"
    has_estimate = True

    def __init__(self, allocation_matrix: np.ndarray, effectiveness: np.ndarray | None = None) -> None:
        super().__init__(allocation_matrix)
        self.effectiveness = np.ones(6)
        if effectiveness is not None:
            self.observe_effectiveness(effectiveness)

    def allocate(
        self,
        wrench_desired: np.ndarray,
        adaptation_signal: np.ndarray,
        dt: float,
        thrust_out: np.ndarray,
        estimate_out: np.ndarray,
    ) -> None:
        """λ = Λ⁻¹ B⁻¹ W_des; the estimate is the truth."""
        oracle_thrust(self.allocation_inverse, self.effectiveness, wrench_desired, thrust_out)
        estimate_out[:] = self.effectiveness

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters (B⁻¹); the engine hands it the true Λ."""
        return KernelSpec(oracle_kernel, self.allocation_inverse.ravel().copy(), energy=no_energy)
