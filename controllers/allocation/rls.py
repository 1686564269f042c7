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

from ..kernel import section
from .base import KernelAllocator, StatelessAllocator
from .constrained import MATRIX, PROBLEM, THRUST_MAX, THRUST_MIN, constrained_thrust
from .wrench_observer import (
    OBSERVER,
    clock_at,
    motor_filtered_at,
    observe_wrench,
    observer_state_size,
    observing_values,
    remember_command,
)
from .wrench_observer import ROW as OBSERVING_ROW

#: The parameter row: the observing allocators' sections, then the estimator's: the covariance's growth per step
#: e^(dt/T_f), P₀, the trace cap and the warm-up (s).
ROW = OBSERVING_ROW.then("estimator")
ESTIMATOR = ROW.index("estimator")
GROWTH, INITIAL_COVARIANCE, MAX_TRACE, WARM_UP = range(4)


def state_size(rotors: int) -> int:
    """The state row: the observer's block, then Λ̂ (N) and P (N×N)."""
    return observer_state_size(rotors) + rotors + rotors * rotors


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
def rls_estimate(dt: float, p: np.ndarray, s: np.ndarray, measured: np.ndarray, rotors: int) -> None:
    """Advance Λ̂ (N, after the observer's state block) by one control step from the measured state (12)."""
    own = section(p, ESTIMATOR)
    estimate = clock_at(rotors) + 1
    covariance_at = estimate + rotors
    if s[clock_at(rotors)] == 0.0:
        for i in range(rotors):
            s[estimate + i] = 1.0
            for j in range(rotors):
                s[covariance_at + rotors * i + j] = own[INITIAL_COVARIANCE] if i == j else 0.0
    produced = observe_wrench(dt, section(p, OBSERVER), s, measured, rotors)
    if s[clock_at(rotors)] <= own[WARM_UP]:
        return
    covariance = s[covariance_at:covariance_at + rotors * rotors]
    thrust = s[motor_filtered_at(rotors):motor_filtered_at(rotors) + rotors]
    matrix = section(p, MATRIX)
    gain = section(p, PROBLEM)  # Pφ, in the constrained allocation's scratch (free until it runs)
    for row in range(6):
        # φ = row `row` of B diag(H[u]); K = Pφ / (1 + φᵀPφ); Λ̂ += K (y − φᵀΛ̂); P −= K (Pφ)ᵀ.
        predicted = 0.0
        quadratic = 0.0
        for a in range(rotors):
            acc = 0.0
            for b in range(rotors):
                acc += covariance[rotors * a + b] * matrix[rotors * row + b] * thrust[b]
            gain[a] = acc
            phi_a = matrix[rotors * row + a] * thrust[a]
            quadratic += phi_a * acc
            predicted += phi_a * s[estimate + a]
        denominator = 1.0 + quadratic
        error = produced[row] - predicted
        for a in range(rotors):
            s[estimate + a] += gain[a] * error / denominator
            for b in range(rotors):
                covariance[rotors * a + b] -= gain[a] * gain[b] / denominator
    trace = 0.0
    for a in range(rotors):
        trace += covariance[(rotors + 1) * a]
    scale = own[GROWTH]
    if trace * scale > own[MAX_TRACE]:
        scale = own[MAX_TRACE] / trace
    for a in range(rotors * rotors):
        covariance[a] *= scale


@njit(cache=True, _nrt=False)
def rls_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: update Λ̂ from the measured state, then the constrained allocation for Λ̂
    (clipped to [0, 1]); p: `ROW`, state: the filters and the last command, then Λ̂ and P."""
    rotors = thrust_out.shape[0]
    rls_estimate(dt, p, state, measured, rotors)
    estimate = clock_at(rotors) + 1
    for i in range(rotors):
        estimate_out[i] = min(max(state[estimate + i], 0.0), 1.0)
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    remember_command(section(p, THRUST_MIN), section(p, THRUST_MAX), state, thrust_out)


class RlsAllocator(KernelAllocator, StatelessAllocator):
    """Recursive least-squares estimate of Λ from the measured state, then constrained allocation for Λ̂. Its state
    row: the observer's filters and last command, then Λ̂ (N) and P (N×N)."""

    name = "rls"
    function = rls_kernel

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float,
                 motor_time_constants: np.ndarray, settings: EstimatorSettings, dt: float) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        self.settings = settings
        rotors = self.rotor_count
        values = observing_values(allocation_matrix, self.allocation_inverse, weights, thrust_min, thrust_max, mass,
                                  inertia, gravity, settings.filter_time,
                                  np.broadcast_to(motor_time_constants, (rotors,)))
        # own parameters: e^(dt/T_f) (P grows by it: forgetting), P₀, trace cap N·P₀, warm-up (s)
        values["estimator"] = [math.exp(dt / settings.forgetting_time), settings.initial_covariance,
                               float(rotors) * settings.initial_covariance, settings.warm_up]
        self._use(ROW.pack(values), np.zeros(state_size(rotors)))
