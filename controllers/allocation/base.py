"""The allocator interface shared by every allocation strategy."""

from typing import Any, Protocol

import numpy as np
from numba import njit

from ..kernel import KernelSpec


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


#: The `measured` argument of a kernel called outside the engine by an allocator that does not read it.
UNMEASURED = np.zeros(12)
UNMEASURED.flags.writeable = False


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


class ObservesEffectiveness:
    """For an allocator allowed to know the true Λ (`knows_effectiveness`): the simulation hands it the live array."""

    knows_effectiveness = True

    def observe_effectiveness(self, effectiveness: np.ndarray) -> None:
        """Read Λ from `effectiveness` (a float64 array of 6, updated in place by whoever injects the faults)."""
        if effectiveness.shape != (6,) or effectiveness.dtype != np.float64:
            raise ValueError("effectiveness must be a float64 array of 6 values")
        self.effectiveness = effectiveness


class KernelAllocator:
    """An allocator whose Python path is its engine kernel (`function`, a class attribute), called with its
    parameter row and its state row, so the two can never disagree. Subclasses call `_use(parameters, state)`."""

    function: Any
    energy: Any = no_energy
    has_estimate = True
    knows_effectiveness = False

    def _use(self, parameters: np.ndarray, initial_state: np.ndarray) -> None:
        self._parameters = np.array(parameters, dtype=np.float64)
        self._pristine = self._parameters.copy()
        self._initial = np.asarray(initial_state, dtype=np.float64)
        self.state = self._initial.copy()
        self.effectiveness = np.ones(6)  # the true Λ, read only by allocators that know it

    def reset(self) -> None:
        """Back to the initial state (and the parameter row as built: a kernel may keep state in its tail)."""
        self.state[:] = self._initial
        self._parameters[:] = self._pristine

    def allocate(self, wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float,
                 thrust_out: np.ndarray, estimate_out: np.ndarray, measured: np.ndarray = UNMEASURED) -> None:
        """Write λ and Λ̂ for this control period and advance the state by dt (s); `measured` (12: position,
        world velocity, ZYX Euler angles, body rates) is read only by estimating allocators."""
        type(self).function(wrench_desired, adaptation_signal, dt, self._parameters, self.state, self.effectiveness,
                            measured, thrust_out, estimate_out)

    def internal_state(self) -> np.ndarray:
        """A read-only view of the state row."""
        view = self.state.view()
        view.flags.writeable = False
        return view

    def kernel(self) -> KernelSpec:
        """The batched engine's kernels, a copy of the parameter row and the initial state."""
        return KernelSpec(type(self).function, self._pristine.copy(), self._initial.copy(), type(self).energy)
