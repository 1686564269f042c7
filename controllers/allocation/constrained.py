"""Constrained allocation: the thrusts that come closest to the desired wrench within the rotors' limits,

    λ = argmin ‖S (B diag(Λ̂) λ − W_des)‖²   subject to   T_min ≤ λ ≤ T_max,

with Λ̂ = 1 (`constrained`), the true Λ (`constrained_oracle`) or an estimator's Λ̂ (`rls`, `fdi`). Where W_des is
deliverable the answer is the exact inverse λ = Λ̂⁻¹B⁻¹W_des, whatever S; where it is not, the weights
S = diag(1, 1, 1, s_rp, s_rp, s_yaw) set the priority: force first, then roll and pitch moment, and yaw given up
first. s_rp = 4 /m weighs a moment error like the thrust error of one rotor at the 0.25 m arm; s_yaw = 0.4 /m makes a
yaw error 100 times cheaper than that (docs/equations.md). A rotor with Λ̂ below LOST_EFFECTIVENESS is treated as
lost: its command is held at the limit nearest zero and the others fly. With more than six rotors the exact
thrusts are the least-norm ones, λ = (BΛ̂)⁺W_des, and the bounded problem is regularised to pick its least-norm
minimiser.
"""

import numpy as np
from numba import njit

from ..kernel import RowLayout, section
from .base import KernelAllocator, ObservesEffectiveness, StatelessAllocator, invertible
from .bounded_least_squares import FIXED, bounded_least_squares, scratch_size
from .linear import MINIMUM_NORM_SCRATCH, minimum_norm_thrust

#: Effectiveness below which a rotor counts as lost.
LOST_EFFECTIVENESS = 1e-3
#: With more than six rotors the least-squares problem has many minimisers; rows √ε·I (√ε this fraction of the
#: largest entry of S·B) pick the one of least Σλᵢ², at a wrench cost far below the solver's tolerance.
REGULARISATION = 1e-4
#: The constrained allocation's parameter row: B (6×N), B⁺ (N×6), S (6), T_min (N), T_max (N), √ε, then scratch the
#: kernel overwrites: the weighted problem A (m×N, m = 6 for a square invertible B, else 6 + N), its target b (m),
#: the solver's variable status (N) and work space, and the exact solve's.
ROW = RowLayout.of("matrix", "inverse", "weights", "thrust_min", "thrust_max", "regularisation", "problem", "target",
                   "status", "solver", "exact")
(MATRIX, INVERSE, WEIGHTS, THRUST_MIN, THRUST_MAX, REGULARISATION_AT, PROBLEM, TARGET, STATUS, SOLVER,
 EXACT) = range(11)


def problem_rows(allocation_matrix: np.ndarray) -> int:
    """Rows m of the least-squares problem: the six wrench rows, and N regularising rows unless B is square and
    invertible (more than six rotors, or a flat vehicle: the minimiser is not unique)."""
    return 6 if invertible(allocation_matrix) else 6 + np.shape(allocation_matrix)[1]


def allocation_values(allocation_matrix: np.ndarray, allocation_inverse: np.ndarray, weights: np.ndarray,
                      thrust_min: np.ndarray, thrust_max: np.ndarray) -> dict[str, object]:
    """The sections of `ROW` (scratch zeroed), for this allocator and those that extend its row (rls, fdi)."""
    matrix = np.asarray(allocation_matrix, dtype=np.float64)
    rotors = matrix.shape[1]
    rows = problem_rows(matrix)
    scale = float(np.max(np.abs(np.asarray(weights)[:, None] * matrix)))
    return {"matrix": matrix, "inverse": allocation_inverse, "weights": weights, "thrust_min": thrust_min,
            "thrust_max": thrust_max, "regularisation": 0.0 if rows == 6 else REGULARISATION * scale,
            "problem": np.zeros(rows * rotors), "target": np.zeros(rows), "status": np.zeros(rotors),
            "solver": np.zeros(scratch_size(rows, rotors)), "exact": np.zeros(MINIMUM_NORM_SCRATCH)}


@njit(cache=True)
def _within(thrust: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    for i in range(thrust.shape[0]):
        if not low[i] <= thrust[i] <= high[i]:
            return False
    return True


@njit(cache=True)
def constrained_thrust(p: np.ndarray, estimate: np.ndarray, wrench_desired: np.ndarray,
                       thrust_out: np.ndarray) -> int:
    """λ for the effectiveness `estimate` (N) from the parameter row p (`ROW`, whose scratch it overwrites).
    Returns the solver's iterations (0: the exact inverse was within the limits)."""
    n = thrust_out.shape[0]
    matrix, weights = section(p, MATRIX), section(p, WEIGHTS)
    low, high = section(p, THRUST_MIN), section(p, THRUST_MAX)
    lost = False
    for i in range(n):
        if estimate[i] < LOST_EFFECTIVENESS:
            lost = True
    if section(p, TARGET).shape[0] == n:  # a square invertible B: no regularising rows
        if not lost:
            inverse = section(p, INVERSE)
            inside = True
            for i in range(6):
                acc = 0.0
                for j in range(6):
                    acc += inverse[6 * i + j] * wrench_desired[j]
                thrust_out[i] = acc / estimate[i]
                if not low[i] <= thrust_out[i] <= high[i]:
                    inside = False
            if inside:
                return 0
    elif minimum_norm_thrust(matrix, estimate, wrench_desired, thrust_out, section(p, EXACT)):
        # Redundant: the exact thrusts of least Σλᵢ² for BΛ̂ (a lost rotor's scale is ~0, so is its thrust).
        if _within(thrust_out, low, high):
            return 0
    a = section(p, PROBLEM)
    b = section(p, TARGET)
    status = section(p, STATUS)
    rows = b.shape[0]
    for r in range(6):
        b[r] = weights[r] * wrench_desired[r]
        for c in range(n):
            a[n * r + c] = weights[r] * matrix[n * r + c] * estimate[c]
    regularisation = section(p, REGULARISATION_AT)[0]
    for r in range(6, rows):
        b[r] = 0.0
        for c in range(n):
            a[n * r + c] = regularisation if c == r - 6 else 0.0
    for i in range(n):
        status[i] = 0.0
        if estimate[i] < LOST_EFFECTIVENESS:
            status[i] = FIXED
            thrust_out[i] = min(max(0.0, low[i]), high[i])
    return bounded_least_squares(a, b, low, high, thrust_out, status, section(p, SOLVER))


@njit(cache=True, _nrt=False)
def constrained_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel with Λ̂ = 1 (no estimate: NaN)."""
    for i in range(estimate_out.shape[0]):
        estimate_out[i] = 1.0
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    for i in range(estimate_out.shape[0]):
        estimate_out[i] = np.nan


@njit(cache=True, _nrt=False)
def constrained_oracle_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel with the true Λ."""
    for i in range(estimate_out.shape[0]):
        estimate_out[i] = effectiveness[i]
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)


class ConstrainedAllocator(KernelAllocator, StatelessAllocator):
    """Constrained allocation with Λ̂ = 1: the nominal inverse where it is within the limits, the best reachable
    wrench (by the priority weights S) where it is not."""

    name = "constrained"
    function = constrained_kernel
    has_estimate = False

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (6,) or not (np.isfinite(weights).all() and (weights > 0).all()):
            raise ValueError(f"weights must be 6 finite positive numbers, got {weights!r}")
        self.weights = weights
        self._use(ROW.pack(allocation_values(allocation_matrix, self.allocation_inverse, weights, thrust_min,
                                             thrust_max)), np.empty(0))


class ConstrainedOracleAllocator(ObservesEffectiveness, ConstrainedAllocator):
    """Constrained allocation with the true Λ (read from the live array the simulation hands over with
    `observe_effectiveness`, as the oracle does): the best any allocator can do within the limits."""

    name = "constrained_oracle"
    function = constrained_oracle_kernel
    has_estimate = True
