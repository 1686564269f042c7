"""Nominal allocation λ = B⁺ W_des: exact for a healthy vehicle, blind to faults (B⁺ = B⁻¹ for six rotors)."""

import numpy as np
from numba import njit

from ..kernel import KernelSpec, RowLayout, section
from .base import StatelessAllocator, no_energy

#: The parameter row: B⁺ (N×6, row-major).
ROW = RowLayout.of("inverse")
INVERSE = 0


@njit(cache=True)
def matrix_vector(matrix: np.ndarray, vector: np.ndarray, out: np.ndarray) -> None:
    """out = matrix @ vector for small dense matrices (no allocation)."""
    for i in range(matrix.shape[0]):
        acc = 0.0
        for j in range(matrix.shape[1]):
            acc += matrix[i, j] * vector[j]
        out[i] = acc


@njit(cache=True)
def pseudo_inverse_times(inverse: np.ndarray, wrench: np.ndarray, out: np.ndarray) -> None:
    """out (N) = B⁺ wrench, with B⁺ flat row-major N×6."""
    for i in range(out.shape[0]):
        acc = 0.0
        for j in range(6):
            acc += inverse[6 * i + j] * wrench[j]
        out[i] = acc


@njit(cache=True, _nrt=False)
def nominal_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: λ = B⁺ W_des. p: `ROW`."""
    pseudo_inverse_times(section(p, INVERSE), wrench_desired, thrust_out)
    for i in range(estimate_out.shape[0]):
        estimate_out[i] = np.nan


class NominalAllocator(StatelessAllocator):
    """λ = B⁺ W_des with B the 6×N allocation matrix (body wrench per newton of rotor thrust); `weights` (N, > 0)
    make B⁺ the weighted pseudo-inverse (a larger weight spares that rotor; no effect with six rotors)."""

    name = "nominal"
    has_estimate = False

    def allocate(
        self,
        wrench_desired: np.ndarray,
        adaptation_signal: np.ndarray,
        dt: float,
        thrust_out: np.ndarray,
        estimate_out: np.ndarray,
    ) -> None:
        """λ = B⁺ W_des; no estimate (NaN)."""
        matrix_vector(self.allocation_inverse, wrench_desired, thrust_out)
        estimate_out[:] = np.nan

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters (B⁺)."""
        return KernelSpec(nominal_kernel, ROW.pack({"inverse": self.allocation_inverse}), energy=no_energy)
