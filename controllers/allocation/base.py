"""The allocator interface shared by every allocation strategy, and the pseudo-inverse they start from.

B is 6×N (rows Fx Fy Fz Mx My Mz, one column per rotor); B⁺ is N×6. For a square B of full rank B⁺ = B⁻¹ (computed
as the inverse, bit for bit the thesis's); for N > 6 the Moore–Penrose pseudo-inverse (or the weighted one), so
that BB⁺ = I and the thesis's Lyapunov argument carries over to the adaptive laws.
"""

from typing import Any, Protocol

import numpy as np
from numba import njit

from ..kernel import KernelSpec, RowLayout


class RankError(ValueError):
    """B cannot be inverted from the right on its actuated axes: their rows are dependent."""


#: Rows of B below this fraction of its largest entry act on no axis (a flat vehicle's Fx and Fy rows: exactly 0).
AXIS_TOLERANCE = 1e-9
#: The actuated axes of a flat multirotor (every thrust axis along body z): Fz, Mx, My, Mz.
FLAT_AXES = (2, 3, 4, 5)
ALL_AXES = (0, 1, 2, 3, 4, 5)


def actuated_axes(allocation_matrix: np.ndarray) -> tuple[int, ...]:
    """The rows of B (0 … 5 for Fx … Mz) that some rotor acts on: all six for a tilted vehicle, (2, 3, 4, 5) for a
    flat one."""
    matrix = np.asarray(allocation_matrix, dtype=np.float64)
    scale = float(np.max(np.abs(matrix))) if matrix.size else 0.0
    if scale == 0.0:
        return ()
    return tuple(int(r) for r in range(matrix.shape[0]) if np.max(np.abs(matrix[r])) > AXIS_TOLERANCE * scale)


def invertible(allocation_matrix: np.ndarray) -> bool:
    """True for a square B of rank 6 (six rotors, fully actuated): B⁺ = B⁻¹ and the allocators' exact paths."""
    matrix = np.asarray(allocation_matrix)
    return matrix.shape == (6, 6) and int(np.linalg.matrix_rank(matrix)) == 6


def pseudo_inverse(allocation_matrix: np.ndarray, weights: np.ndarray | None = None,
                   needs_all_axes: bool = False) -> np.ndarray:
    """B⁺ (N×6) with B B⁺ = I on the actuated axes: B⁻¹ for a square B of rank 6; otherwise the Moore–Penrose
    pseudo-inverse of the actuated rows B_a, Bₐᵀ(BₐBₐᵀ)⁻¹ (the thrusts of least Σλᵢ² that produce the wrench on those
    axes), or with per-rotor `weights` wᵢ > 0 the weighted one W⁻¹Bₐᵀ(BₐW⁻¹Bₐᵀ)⁻¹ (least Σ wᵢλᵢ²: a larger weight spares
    that rotor). The columns of the axes no rotor acts on (a flat vehicle's Fx, Fy) are zero: those components of a
    wrench are ignored. RankError when the actuated rows are dependent, or when `needs_all_axes` and some axis is
    not actuated."""
    matrix = np.asarray(allocation_matrix, dtype=np.float64)
    if matrix.ndim != 2 or matrix.shape[0] != 6 or matrix.shape[1] < 1:
        raise ValueError(f"the allocation matrix must be 6×N, got shape {matrix.shape}")
    axes = actuated_axes(matrix)
    rank = int(np.linalg.matrix_rank(matrix))
    if rank < 6 and (needs_all_axes or rank < len(axes)):
        raise RankError(f"the allocation matrix has rank {rank} < 6: the vehicle is not fully actuated (this "
                        "allocation needs every wrench axis)" if needs_all_axes or len(axes) == 6 else
                        f"the allocation matrix has rank {rank} on its {len(axes)} actuated axes")
    rotors = matrix.shape[1]
    if weights is not None:
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (rotors,) or not (np.isfinite(weights).all() and (weights > 0).all()):
            raise ValueError(f"rotor weights must be {rotors} finite numbers > 0, got {weights.tolist()}")
    if rotors == 6 and rank == 6:
        return np.linalg.inv(matrix)  # the unique inverse; weights do not change it
    rows = matrix[list(axes)]
    inverse = np.zeros((rotors, 6))
    if weights is None:
        inverse[:, list(axes)] = rows.T @ np.linalg.inv(rows @ rows.T)
        return inverse
    inverse_weights = 1.0 / weights
    inverse[:, list(axes)] = (inverse_weights[:, None] * rows.T) @ np.linalg.inv((rows * inverse_weights) @ rows.T)
    return inverse


def leverage(allocation_matrix: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """diag(B⁺B) (N): 1 for a square B (exactly), below 1 for a redundant one. The adaptive laws read their
    effectiveness estimate as Λ̂ᵢ = (B⁺B)ᵢᵢ / ((B⁺ + Θ̂)B)ᵢᵢ, which is Λᵢ at Θ̂ = Θ* = (Λ⁻¹ − I)B⁺."""
    if inverse.shape[0] == inverse.shape[1]:
        return np.ones(inverse.shape[0])
    return np.einsum("ij,ji->i", inverse, allocation_matrix)


@njit(cache=True, _nrt=False)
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
        """Write λ (N, newtons) for this control period and Λ̂ (N), then advance the internal state by dt (s)."""

    def internal_state(self) -> np.ndarray:
        """A read-only view of the adaptive parameters (flattened; empty when there are none)."""


#: The `measured` argument of a kernel called outside the engine by an allocator that does not read it.
UNMEASURED = np.zeros(12)
UNMEASURED.flags.writeable = False


class StatelessAllocator:
    """Shared part of allocators without adaptive parameters: B, B⁺ (`allocation_inverse`), a no-op reset and an
    empty state."""

    name = "stateless"
    has_estimate = False
    knows_effectiveness = False
    _EMPTY = np.empty(0)
    _EMPTY.flags.writeable = False

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray | None = None) -> None:
        self.allocation_matrix = np.array(allocation_matrix, dtype=np.float64)
        self.allocation_inverse = pseudo_inverse(self.allocation_matrix, weights)

    @property
    def rotor_count(self) -> int:
        """N."""
        return self.allocation_matrix.shape[1]

    def reset(self) -> None:
        """Nothing to reset."""

    def internal_state(self) -> np.ndarray:
        """No adaptive parameters."""
        return self._EMPTY


#: The parameter row of the adaptive laws: B (6×N, row-major), B⁺ (N×6), diag(B⁺B) (N), δ.
GAIN_ROW = RowLayout.of("matrix", "inverse", "leverage", "gain")
MATRIX, INVERSE, LEVERAGE, GAIN = range(4)


class GainAdaptiveAllocator:
    """Shared part of the adaptive laws: B, B⁺ and the gain δ > 0, and the kernel parameter row `GAIN_ROW` they
    all read; each law adds its own state, update and energy."""

    has_estimate = True
    knows_effectiveness = False
    row = GAIN_ROW

    def __init__(self, allocation_matrix: np.ndarray, gain: float, weights: np.ndarray | None = None) -> None:
        if not (np.isfinite(gain) and gain > 0.0):
            raise ValueError(f"adaptation gain must be positive, got {gain!r}")
        self.allocation_matrix = np.array(allocation_matrix, dtype=np.float64)
        self.allocation_inverse = pseudo_inverse(self.allocation_matrix, weights)
        self.gain = float(gain)

    @property
    def rotor_count(self) -> int:
        """N."""
        return self.allocation_matrix.shape[1]

    def row_values(self) -> dict[str, object]:
        """The sections of `GAIN_ROW`."""
        return {"matrix": self.allocation_matrix, "inverse": self.allocation_inverse,
                "leverage": leverage(self.allocation_matrix, self.allocation_inverse), "gain": self.gain}

    def kernel_parameters(self) -> np.ndarray:
        """The packed row: [B (6N), B⁺ (6N), diag(B⁺B) (N), δ] after its header."""
        return self.row.pack(self.row_values())


class ObservesEffectiveness:
    """For an allocator allowed to know the true Λ (`knows_effectiveness`): the simulation hands it the live array."""

    knows_effectiveness = True

    def observe_effectiveness(self, effectiveness: np.ndarray) -> None:
        """Read Λ from `effectiveness` (a float64 array of N, updated in place by whoever injects the faults)."""
        rotors = self.allocation_matrix.shape[1]
        if effectiveness.shape != (rotors,) or effectiveness.dtype != np.float64:
            raise ValueError(f"effectiveness must be a float64 array of {rotors} values")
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
        # the true Λ, read only by allocators that know it
        self.effectiveness = np.ones(np.asarray(self.allocation_matrix).shape[1])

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
