"""Indirect adaptive allocation: estimate Λ by recursive least squares from the wrench the vehicle actually
produced (observed from the measured state: wrench_observer.py, y ≈ B diag(H[u]) Λ), then allocate with the
constrained allocator for that Λ̂ (the exact (BΛ̂)⁻¹ wherever it is within the limits).

Each step adds the six equations y = B diag(H[u]) Λ, one row at a time, to an RLS estimate with exponential
forgetting (time constant T_f) and a cap on the covariance's trace against wind-up. Unlike the direct law it needs
no excitation: B diag(u) is invertible whenever every rotor turns.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .base import KernelAllocator, StatelessAllocator
from .constrained import MATRIX, THRUST_MAX, THRUST_MIN, constrained_thrust
from .wrench_observer import (
    CLOCK,
    MOTOR_FILTERED,
    OBSERVER,
    OBSERVER_PARAMETERS,
    OBSERVER_STATE,
    OWN,
    observe_wrench,
    observing_row,
    remember_command,
)

# The parameter row: the constrained allocation's, the observer's, then these.
GROWTH = OWN
INITIAL_COVARIANCE, MAX_TRACE, WARM_UP = GROWTH + 1, GROWTH + 2, GROWTH + 3
PARAMETERS = GROWTH + 4
# The state row: the observer's, then Λ̂ and P.
ESTIMATE = OBSERVER_STATE
COVARIANCE = ESTIMATE + 6
STATE = COVARIANCE + 36


@dataclass(frozen=True)
class EstimatorSettings:
    """filter_time τ (s) of the derivative filter; forgetting_time T_f (s): old equations weigh e^(−age/T_f);
    initial_covariance P₀ (per N² of regressor); warm_up (s): no updates while the filters settle."""

    filter_time: float = 0.05
    forgetting_time: float = 0.2
    initial_covariance: float = 0.01
    warm_up: float = 0.25

    def __post_init__(self) -> None:
        for name in ("filter_time", "forgetting_time", "initial_covariance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.warm_up) and self.warm_up >= 0.0):
            raise ValueError(f"warm_up must be a finite number ≥ 0, got {self.warm_up!r}")


@njit(cache=True)
def rls_estimate(dt: float, p: np.ndarray, s: np.ndarray, measured: np.ndarray) -> None:
    """Advance Λ̂ = s[ESTIMATE:ESTIMATE + 6] by one control step from the measured state (12)."""
    if s[CLOCK] == 0.0:
        for i in range(6):
            s[ESTIMATE + i] = 1.0
            for j in range(6):
                s[COVARIANCE + 6 * i + j] = p[INITIAL_COVARIANCE] if i == j else 0.0
    produced = observe_wrench(dt, p[OBSERVER:OBSERVER + OBSERVER_PARAMETERS], s, measured)
    if s[CLOCK] <= p[WARM_UP]:
        return
    covariance = s[COVARIANCE:COVARIANCE + 36]
    thrust = s[MOTOR_FILTERED:MOTOR_FILTERED + 6]
    gain = p[MATRIX:MATRIX + 6]  # Pφ, in the constrained allocation's scratch (free until it runs)
    for row in range(6):
        # φ = row `row` of B diag(H[u]); K = Pφ / (1 + φᵀPφ); Λ̂ += K (y − φᵀΛ̂); P −= K (Pφ)ᵀ.
        predicted = 0.0
        quadratic = 0.0
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += covariance[6 * a + b] * p[6 * row + b] * thrust[b]
            gain[a] = acc
            phi_a = p[6 * row + a] * thrust[a]
            quadratic += phi_a * acc
            predicted += phi_a * s[ESTIMATE + a]
        denominator = 1.0 + quadratic
        error = produced[row] - predicted
        for a in range(6):
            s[ESTIMATE + a] += gain[a] * error / denominator
            for b in range(6):
                covariance[6 * a + b] -= gain[a] * gain[b] / denominator
    trace = 0.0
    for a in range(6):
        trace += covariance[7 * a]
    scale = p[GROWTH]
    if trace * scale > p[MAX_TRACE]:
        scale = p[MAX_TRACE] / trace
    for a in range(36):
        covariance[a] *= scale


@njit(cache=True)
def rls_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: update Λ̂ from the measured state, then the constrained allocation for Λ̂
    (clipped to [0, 1]); p: `RlsAllocator.kernel_parameters`, state: Λ̂, P, the filters and the last command."""
    rls_estimate(dt, p, state, measured)
    for i in range(6):
        estimate_out[i] = min(max(state[ESTIMATE + i], 0.0), 1.0)
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    remember_command(p[THRUST_MIN:THRUST_MIN + 6], p[THRUST_MAX:THRUST_MAX + 6], state, thrust_out)


class RlsAllocator(KernelAllocator, StatelessAllocator):
    """Recursive least-squares estimate of Λ from the measured state, then constrained allocation for Λ̂. Its state
    row: the observer's filters and last command, then Λ̂ (6) and P (36)."""

    name = "rls"
    function = rls_kernel

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float,
                 motor_time_constant: float, settings: EstimatorSettings, dt: float) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        self.settings = settings
        # own parameters: e^(dt/T_f) (P grows by it: forgetting), P₀, trace cap 6P₀, warm-up (s)
        own = [math.exp(dt / settings.forgetting_time), settings.initial_covariance, 6.0 * settings.initial_covariance,
               settings.warm_up]
        self._use(observing_row(allocation_matrix, weights, thrust_min, thrust_max, mass, inertia, gravity,
                                settings.filter_time, motor_time_constant, own), np.zeros(STATE))
        assert self._parameters.size == PARAMETERS
