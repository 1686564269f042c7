"""Constrained allocation: the thrusts that come closest to the desired wrench within the rotors' limits,

    λ = argmin ‖S (B diag(Λ̂) λ − W_des)‖²   subject to   T_min ≤ λ ≤ T_max,

with Λ̂ = 1 (`constrained`), the true Λ (`constrained_oracle`) or an estimator's Λ̂ (`rls`, `fdi`). Where W_des is
deliverable the answer is the exact inverse λ = Λ̂⁻¹B⁻¹W_des, whatever S; where it is not, the weights
S = diag(1, 1, 1, s_rp, s_rp, s_yaw) set the priority: force first, then roll and pitch moment, and yaw given up
first. s_rp = 4 /m weighs a moment error like the thrust error of one rotor at the 0.25 m arm; s_yaw = 0.4 /m makes a
yaw error 100 times cheaper than that (docs/equations.md). A rotor with Λ̂ below LOST_EFFECTIVENESS is treated as
lost: its command is held at the limit nearest zero and the other five fly.
"""

import numpy as np
from numba import njit

from .base import KernelAllocator, ObservesEffectiveness, StatelessAllocator
from .bounded_least_squares import FIXED, SCRATCH, bounded_least_squares

#: Effectiveness below which a rotor counts as lost.
LOST_EFFECTIVENESS = 1e-3
# The allocation part of an allocator's parameter row (`allocation_parameters`), then its scratch.
INVERSE, WEIGHTS, THRUST_MIN, THRUST_MAX = 36, 72, 78, 84
MATRIX, TARGET, STATUS, SOLVER = 90, 126, 132, 138
ALLOCATION_PARAMETERS = SOLVER + SCRATCH


def allocation_parameters(allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                          thrust_max: np.ndarray) -> np.ndarray:
    """[B (36), B⁻¹ (36), S (6), T_min (6), T_max (6)] and zeroed scratch for the solver (the kernel's to use)."""
    row = np.zeros(ALLOCATION_PARAMETERS)
    row[0:36] = np.asarray(allocation_matrix, dtype=np.float64).ravel()
    row[INVERSE:INVERSE + 36] = np.linalg.inv(allocation_matrix).ravel()
    row[WEIGHTS:WEIGHTS + 6] = weights
    row[THRUST_MIN:THRUST_MIN + 6] = thrust_min
    row[THRUST_MAX:THRUST_MAX + 6] = thrust_max
    return row


@njit(cache=True)
def constrained_thrust(p: np.ndarray, estimate: np.ndarray, wrench_desired: np.ndarray,
                       thrust_out: np.ndarray) -> int:
    """λ for the effectiveness `estimate` (6) from the parameter row p (`allocation_parameters`, whose scratch it
    overwrites). Returns the solver's iterations (0: the exact inverse was within the limits)."""
    lost = False
    for i in range(6):
        if estimate[i] < LOST_EFFECTIVENESS:
            lost = True
    if not lost:
        inside = True
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += p[INVERSE + 6 * i + j] * wrench_desired[j]
            thrust_out[i] = acc / estimate[i]
            if not p[THRUST_MIN + i] <= thrust_out[i] <= p[THRUST_MAX + i]:
                inside = False
        if inside:
            return 0
    a = p[MATRIX:MATRIX + 36]
    b = p[TARGET:TARGET + 6]
    status = p[STATUS:STATUS + 6]
    for r in range(6):
        b[r] = p[WEIGHTS + r] * wrench_desired[r]
        for c in range(6):
            a[6 * r + c] = p[WEIGHTS + r] * p[6 * r + c] * estimate[c]
    for i in range(6):
        status[i] = 0.0
        if estimate[i] < LOST_EFFECTIVENESS:
            status[i] = FIXED
            thrust_out[i] = min(max(0.0, p[THRUST_MIN + i]), p[THRUST_MAX + i])
    return bounded_least_squares(a, b, p[THRUST_MIN:THRUST_MIN + 6], p[THRUST_MAX:THRUST_MAX + 6], thrust_out,
                                 status, p[SOLVER:SOLVER + SCRATCH])


@njit(cache=True)
def constrained_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel with Λ̂ = 1 (no estimate: NaN)."""
    for i in range(6):
        estimate_out[i] = 1.0
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    for i in range(6):
        estimate_out[i] = np.nan


@njit(cache=True)
def constrained_oracle_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel with the true Λ."""
    for i in range(6):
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
        self._use(allocation_parameters(allocation_matrix, weights, thrust_min, thrust_max), np.empty(0))


class ConstrainedOracleAllocator(ObservesEffectiveness, ConstrainedAllocator):
    """Constrained allocation with the true Λ (read from the live array the simulation hands over with
    `observe_effectiveness`, as the oracle does): the best any allocator can do within the limits."""

    name = "constrained_oracle"
    function = constrained_oracle_kernel
    has_estimate = True
