"""Fault detection and isolation as a flight stack does it: a residual test that declares a rotor failed and removes
it from the allocation. Binary: a rotor is healthy (Λ̂ = 1) or failed (Λ̂ = 0); partial faults below the threshold
are ignored.

The residual is the observed wrench (wrench_observer.py) minus the healthy prediction, e = y − B H[u]. Under the
hypothesis "rotor i lost a fraction dᵢ", e ≈ −dᵢ H[uᵢ] bᵢ (bᵢ: column i of B), so the least-squares dᵢ is
−bᵢᵀe / (H[uᵢ] |bᵢ|²). The rotor whose hypothesis fits best is isolated; when its dᵢ stays above `threshold` for
`delay` seconds it is declared failed (latched, up to `max_failures` rotors) and the constrained allocator flies
the others. Its Λ̂ = 0 is what the engine reports as a `rotor_isolated` event.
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

THRESHOLD = OWN
DELAY, WARM_UP, MAX_FAILURES = THRESHOLD + 1, THRESHOLD + 2, THRESHOLD + 3
PARAMETERS = THRESHOLD + 4
TIMERS = OBSERVER_STATE
DECLARED = TIMERS + 6
STATE = DECLARED + 6
#: Rotors whose filtered thrust is below this (N) cannot be judged: their column explains nothing.
JUDGED_THRUST = 0.2


@dataclass(frozen=True)
class DetectorSettings:
    """threshold: the loss fraction dᵢ (0–1) that counts as a failure; delay (s) it must persist; filter_time τ
    (s) of the wrench observer; warm_up (s) before any judgement; max_failures: rotors that may be declared."""

    threshold: float = 0.7
    delay: float = 0.1
    filter_time: float = 0.05
    warm_up: float = 0.25
    max_failures: int = 1

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], got {self.threshold!r}")
        for name in ("delay", "warm_up"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {getattr(self, name)!r}")
        if not (math.isfinite(self.filter_time) and self.filter_time > 0.0):
            raise ValueError(f"filter_time must be a finite number > 0, got {self.filter_time!r}")
        if not 0 <= self.max_failures <= 6:
            raise ValueError(f"max_failures must be in [0, 6], got {self.max_failures!r}")


@njit(cache=True)
def fdi_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: the residual test on the observed wrench, then the constrained allocation
    without the declared rotors."""
    produced = observe_wrench(dt, p[OBSERVER:OBSERVER + OBSERVER_PARAMETERS], state, measured)
    declared = 0
    for i in range(6):
        declared += 1 if state[DECLARED + i] > 0.0 else 0
    if state[CLOCK] > p[WARM_UP] and declared < p[MAX_FAILURES]:
        thrust = state[MOTOR_FILTERED:MOTOR_FILTERED + 6]
        residual = p[MATRIX:MATRIX + 6]  # e = y − B H[u], in the constrained allocation's scratch (free until it runs)
        for r in range(6):
            predicted = 0.0
            for c in range(6):
                predicted += p[6 * r + c] * thrust[c]
            residual[r] = produced[r] - predicted
        best, best_fit, best_loss = -1, np.inf, 0.0
        for i in range(6):
            if state[DECLARED + i] > 0.0 or thrust[i] < JUDGED_THRUST:
                continue
            column_norm, projection = 0.0, 0.0
            for r in range(6):
                column = p[6 * r + i] * thrust[i]
                column_norm += column * column
                projection += column * residual[r]
            loss = -projection / column_norm
            fit = 0.0
            for r in range(6):
                misfit = residual[r] + loss * p[6 * r + i] * thrust[i]
                fit += misfit * misfit
            if fit < best_fit:
                best, best_fit, best_loss = i, fit, loss
        for i in range(6):
            if i == best and best_loss > p[THRESHOLD]:
                state[TIMERS + i] += dt
                if state[TIMERS + i] >= p[DELAY] - 1e-12:
                    state[DECLARED + i] = 1.0
            else:
                state[TIMERS + i] = 0.0
    for i in range(6):
        estimate_out[i] = 0.0 if state[DECLARED + i] > 0.0 else 1.0
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    remember_command(p[THRUST_MIN:THRUST_MIN + 6], p[THRUST_MAX:THRUST_MAX + 6], state, thrust_out)


class FdiAllocator(KernelAllocator, StatelessAllocator):
    """Residual-based detection and isolation of a failed rotor, then constrained allocation without it. Its state
    row: the observer's filters and last command, the detection timers (6, s) and the declared flags (6)."""

    name = "fdi"
    function = fdi_kernel

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float,
                 motor_time_constant: float, settings: DetectorSettings) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        self.settings = settings
        own = [settings.threshold, settings.delay, settings.warm_up, float(settings.max_failures)]
        self._use(observing_row(allocation_matrix, weights, thrust_min, thrust_max, mass, inertia, gravity,
                                settings.filter_time, motor_time_constant, own), np.zeros(STATE))
        assert self._parameters.size == PARAMETERS
