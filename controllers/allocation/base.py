"""The allocator interface shared by every allocation strategy."""

from typing import Protocol

import numpy as np
from numba import njit


@njit(cache=True)
def no_energy(p: np.ndarray, state: np.ndarray, effectiveness: np.ndarray) -> float:
    """The parameter-error energy of an allocator without adaptive parameters: 0."""
    return 0.0


class Allocator(Protocol):
    """Maps (W_des, ξ) to rotor thrust commands and updates its own internal state.

    W_des = [F; M]: body-frame force (N) and moment about the centre of mass (N·m). ξ: the adaptation signal
    g(x)ᵀ∂V₀/∂x that the baseline controller supplies (for backstepping ξ = [Rᵀe₁; e₂]); allocators that do not
    adapt ignore it. Any controller that supplies W_des and its own ξ can use any allocator unchanged.
    """

    name: str
    #: True when `allocate` writes an effectiveness estimate Λ̂ (else it writes NaN).
    has_estimate: bool
    #: True only for an allocator allowed to know the true Λ (the oracle): the simulation then calls its
    #: `observe_effectiveness(array)` with the live array it injects into the physics.
    knows_effectiveness: bool

    def reset(self) -> None:
        """Return to the initial internal state (Θ̂ = 0 for the adaptive law)."""

    def allocate(
        self,
        wrench_desired: np.ndarray,
        adaptation_signal: np.ndarray,
        dt: float,
        thrust_out: np.ndarray,
        estimate_out: np.ndarray,
    ) -> None:
        """Write λ (6, N) for this control period and Λ̂ (6), then advance the internal state by dt (s)."""

    def internal_state(self) -> np.ndarray:
        """A read-only view of the adaptive parameters (flattened; empty when there are none)."""


class StatelessAllocator:
    """Shared part of allocators without adaptive parameters: B, B⁻¹, a no-op reset and an empty state."""

    name = "stateless"
    has_estimate = False
    knows_effectiveness = False
    _EMPTY = np.empty(0)
    _EMPTY.flags.writeable = False

    def __init__(self, allocation_matrix: np.ndarray) -> None:
        self.allocation_matrix = np.array(allocation_matrix, dtype=np.float64)
        self.allocation_inverse = np.linalg.inv(self.allocation_matrix)

    def reset(self) -> None:
        """Nothing to reset."""

    def internal_state(self) -> np.ndarray:
        """No adaptive parameters."""
        return self._EMPTY


class GainAdaptiveAllocator:
    """Shared part of the adaptive laws: B, B⁻¹ and the gain δ > 0, and the kernel parameter row [B, B⁻¹, δ]
    (row-major) they all read; each law adds its own state, update and energy."""

    has_estimate = True
    knows_effectiveness = False

    def __init__(self, allocation_matrix: np.ndarray, gain: float) -> None:
        if not (np.isfinite(gain) and gain > 0.0):
            raise ValueError(f"adaptation gain must be positive, got {gain!r}")
        self.allocation_matrix = np.array(allocation_matrix, dtype=np.float64)
        self.allocation_inverse = np.linalg.inv(self.allocation_matrix)
        self.gain = float(gain)

    def kernel_parameters(self) -> np.ndarray:
        """[B (36), B⁻¹ (36), δ]."""
        return np.concatenate([self.allocation_matrix.ravel(), self.allocation_inverse.ravel(), [self.gain]])
