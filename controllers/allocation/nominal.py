"""Nominal allocation λ = B⁻¹ W_des: exact for a healthy vehicle, blind to faults."""

import numpy as np
from numba import njit

from ..kernel import KernelSpec
from .base import StatelessAllocator, no_energy


@njit(cache=True)
def matrix_vector(matrix: np.ndarray, vector: np.ndarray, out: np.ndarray) -> None:
    """out = matrix @ vector for small dense matrices (no allocation)."""
    for i in range(matrix.shape[0]):
        acc = 0.0
        for j in range(matrix.shape[1]):
            acc += matrix[i, j] * vector[j]
        out[i] = acc


@njit(cache=True)
def nominal_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: λ = B⁻¹ W_des. p = B⁻¹ (36, row-major)."""
    matrix_vector(p[0:36].reshape((6, 6)), wrench_desired, thrust_out)
    estimate_out[:] = np.nan


class NominalAllocator(StatelessAllocator):
    """λ = B⁻¹ W_des with B the 6×6 allocation matrix (body wrench per newton of rotor thrust)."""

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
        """λ = B⁻¹ W_des; no estimate (NaN)."""
        matrix_vector(self.allocation_inverse, wrench_desired, thrust_out)
        estimate_out[:] = np.nan

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters (B⁻¹)."""
        return KernelSpec(nominal_kernel, self.allocation_inverse.ravel().copy(), energy=no_energy)
