"""Oracle allocation with the true effectiveness Λ: the best any allocator can do without limits.

With a square invertible B (six rotors, fully actuated) λ = (BΛ)⁻¹ W_des = Λ⁻¹B⁻¹W_des; otherwise the exact
thrusts of least Σλᵢ², λ = (BΛ)⁺W_des on the axes BΛ acts on independently (a flat vehicle's four; an axis left
dependent by lost rotors is dropped), which stays exact after a rotor is lost as long as the others keep those axes
(a redundant vehicle's point).
"""

import numpy as np
from numba import njit

from ..kernel import KernelSpec, RowLayout, section
from .base import ObservesEffectiveness, StatelessAllocator, invertible, no_energy
from .linear import MINIMUM_NORM_SCRATCH, minimum_norm_thrust

#: The smallest effectiveness the oracle divides by (a lost rotor cannot be inverted; its command becomes large).
SMALLEST_DIVISOR = 1e-6
#: The parameter row: B (6×N), B⁺ (N×6), 1 when B is square and invertible (else 0), scratch for the least-norm
#: solve.
ROW = RowLayout.of("matrix", "inverse", "invertible", "scratch")
MATRIX, INVERSE, INVERTIBLE, SCRATCH = range(4)


@njit(cache=True)
def oracle_thrust(
    allocation_inverse: np.ndarray, effectiveness: np.ndarray, wrench_desired: np.ndarray, thrust_out: np.ndarray
) -> None:
    """λᵢ = (B⁺ W_des)ᵢ / Λᵢ (B⁺ flat row-major N×6)."""
    for i in range(thrust_out.shape[0]):
        acc = 0.0
        for j in range(6):
            acc += allocation_inverse[6 * i + j] * wrench_desired[j]
        thrust_out[i] = acc / max(effectiveness[i], SMALLEST_DIVISOR)


@njit(cache=True, _nrt=False)
def oracle_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: λ = (BΛ)⁺W_des with the true Λ. p: `ROW`."""
    n = thrust_out.shape[0]
    if section(p, INVERTIBLE)[0] == 1.0 or not minimum_norm_thrust(
            section(p, MATRIX), effectiveness, wrench_desired, thrust_out, section(p, SCRATCH)):
        oracle_thrust(section(p, INVERSE), effectiveness, wrench_desired, thrust_out)
    for i in range(n):
        estimate_out[i] = effectiveness[i]


class OracleAllocator(ObservesEffectiveness, StatelessAllocator):
    """Knows the true effectiveness: reads the live array of Λ (N) that the simulation injects into the physics,
    handed to it with `observe_effectiveness` (every simulation does so for an allocator that `knows_effectiveness`);
    until then Λ = 1."""

    name = "oracle"
    has_estimate = True

    def __init__(self, allocation_matrix: np.ndarray, effectiveness: np.ndarray | None = None) -> None:
        super().__init__(allocation_matrix)
        self.effectiveness = np.ones(self.rotor_count)
        self._row = self._pack()
        if effectiveness is not None:
            self.observe_effectiveness(effectiveness)

    def _pack(self) -> np.ndarray:
        return ROW.pack({"matrix": self.allocation_matrix, "inverse": self.allocation_inverse,
                         "invertible": float(invertible(self.allocation_matrix)),
                         "scratch": np.zeros(MINIMUM_NORM_SCRATCH)})

    def allocate(
        self,
        wrench_desired: np.ndarray,
        adaptation_signal: np.ndarray,
        dt: float,
        thrust_out: np.ndarray,
        estimate_out: np.ndarray,
    ) -> None:
        """λ = (BΛ)⁺ W_des; the estimate is the truth."""
        oracle_kernel(wrench_desired, adaptation_signal, dt, self._row, np.empty(0), self.effectiveness,
                      np.zeros(12), thrust_out, estimate_out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters; the engine hands it the true Λ."""
        return KernelSpec(oracle_kernel, self._pack(), energy=no_energy)
