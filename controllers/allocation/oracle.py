"""Oracle allocation λ = (BΛ)⁻¹ W_des with the true effectiveness Λ: the best any allocator can do."""

import numpy as np
from numba import njit

from .base import StatelessAllocator

#: Effectiveness below which a rotor is treated as this small (a lost rotor cannot be inverted).
EFFECTIVENESS_FLOOR = 1e-6


@njit(cache=True)
def oracle_thrust(
    allocation_inverse: np.ndarray, effectiveness: np.ndarray, wrench_desired: np.ndarray, thrust_out: np.ndarray
) -> None:
    """λᵢ = (B⁻¹ W_des)ᵢ / Λᵢ."""
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += allocation_inverse[i, j] * wrench_desired[j]
        thrust_out[i] = acc / max(effectiveness[i], EFFECTIVENESS_FLOOR)


class OracleAllocator(StatelessAllocator):
    """Knows the true effectiveness: reads `effectiveness` (6, shared with whoever injects the faults) each call."""

    name = "oracle"
    has_estimate = True

    def __init__(self, allocation_matrix: np.ndarray, effectiveness: np.ndarray) -> None:
        super().__init__(allocation_matrix)
        if effectiveness.shape != (6,) or effectiveness.dtype != np.float64:
            raise ValueError("effectiveness must be a float64 array of 6 values")
        self.effectiveness = effectiveness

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
