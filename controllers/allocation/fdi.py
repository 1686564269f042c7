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

#: The parameter row: the observing allocators' sections, then the detector's: threshold, delay (s), warm-up (s),
#: the most rotors it may declare failed.
ROW = OBSERVING_ROW.then("detector", "told")
DETECTOR = ROW.index("detector")
THRESHOLD, DELAY, WARM_UP, MAX_FAILURES = range(4)
#: The told section: detected faults (`detected = true`, PX4's failure injection), one row each of the rotor's
#: index, the start and end (s) and the effectiveness the flight controller is told it has: a rotor told 0 is
#: declared failed at the start without the residual test, one told Λ > 0 is allocated with Λ̂ = Λ.
TOLD = ROW.index("told")
TOLD_WIDTH = 4
#: Rotors whose filtered thrust is below this (N) cannot be judged: their column explains nothing.
JUDGED_THRUST = 0.2


def state_size(rotors: int) -> int:
    """The state row: the observer's block, then the detection timers (N, s) and the declared flags (N)."""
    return observer_state_size(rotors) + 2 * rotors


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
        # open at 1: a rotor is declared when its fitted loss is above the threshold, and a total loss fits 1
        # (not more), so a threshold of 1 would never declare anything
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {self.threshold!r}")
        for name in ("delay", "warm_up"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {getattr(self, name)!r}")
        if not (math.isfinite(self.filter_time) and self.filter_time > 0.0):
            raise ValueError(f"filter_time must be a finite number > 0, got {self.filter_time!r}")
        if not 0 <= self.max_failures <= 32:
            raise ValueError(f"max_failures must be in [0, 32] (and at most the vehicle's rotors), got "
                             f"{self.max_failures!r}")


@njit(cache=True, inline="always")
def declared_at(rotors: int) -> int:
    """Where the declared flags (N) start in the state row."""
    return clock_at(rotors) + 1 + rotors


@njit(cache=True)
def detect_failures(dt: float, p: np.ndarray, state: np.ndarray, measured: np.ndarray, rotors: int) -> None:
    """The residual test on the observed wrench: advances the timers and latches the declared flags in `state`."""
    own = section(p, DETECTOR)
    timers = clock_at(rotors) + 1
    flags = declared_at(rotors)
    told = section(p, TOLD)
    now = state[clock_at(rotors)]  # (this step's time: the observer advances the clock)
    for f in range(told.shape[0] // TOLD_WIDTH):
        if told[TOLD_WIDTH * f + 3] == 0.0 and told[TOLD_WIDTH * f + 1] - 1e-9 <= now:
            state[flags + int(told[TOLD_WIDTH * f])] = 1.0  # told it failed: declared, latched
    produced = observe_wrench(dt, section(p, OBSERVER), state, measured, rotors)
    declared = 0
    for i in range(rotors):
        declared += 1 if state[flags + i] > 0.0 else 0
    if state[clock_at(rotors)] > own[WARM_UP] and declared < own[MAX_FAILURES]:
        thrust = state[motor_filtered_at(rotors):motor_filtered_at(rotors) + rotors]
        matrix = section(p, MATRIX)
        residual = section(p, PROBLEM)  # e = y − B H[u], in the constrained allocation's scratch (free until it runs)
        for r in range(6):
            predicted = 0.0
            for c in range(rotors):
                predicted += matrix[rotors * r + c] * thrust[c]
            residual[r] = produced[r] - predicted
        best, best_fit, best_loss = -1, np.inf, 0.0
        for i in range(rotors):
            if state[flags + i] > 0.0 or thrust[i] < JUDGED_THRUST:
                continue
            column_norm, projection = 0.0, 0.0
            for r in range(6):
                column = matrix[rotors * r + i] * thrust[i]
                column_norm += column * column
                projection += column * residual[r]
            loss = -projection / column_norm
            fit = 0.0
            for r in range(6):
                misfit = residual[r] + loss * matrix[rotors * r + i] * thrust[i]
                fit += misfit * misfit
            if fit < best_fit:
                best, best_fit, best_loss = i, fit, loss
        for i in range(rotors):
            if i == best and best_loss > own[THRESHOLD]:
                state[timers + i] += dt
                if state[timers + i] >= own[DELAY] - 1e-12:
                    state[flags + i] = 1.0
            else:
                state[timers + i] = 0.0


@njit(cache=True, _nrt=False)
def apply_told(p: np.ndarray, state: np.ndarray, rotors: int, dt: float, estimate: np.ndarray) -> None:
    """Λ̂ᵢ ← min(Λ̂ᵢ, Λ told) for the rotors told a partial loss at this step (after detect_failures: the clock has
    passed it, the step's time is the clock less dt)."""
    told = section(p, TOLD)
    now = state[clock_at(rotors)] - dt
    for f in range(told.shape[0] // TOLD_WIDTH):
        start, end, value = told[TOLD_WIDTH * f + 1], told[TOLD_WIDTH * f + 2], told[TOLD_WIDTH * f + 3]
        i = int(told[TOLD_WIDTH * f])
        if value > 0.0 and start - 1e-9 <= now < end - 1e-9:
            estimate[i] = min(estimate[i], value)


@njit(cache=True, _nrt=False)
def fdi_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: the residual test on the observed wrench, then the constrained allocation
    without the declared rotors."""
    rotors = thrust_out.shape[0]
    detect_failures(dt, p, state, measured, rotors)
    flags = declared_at(rotors)
    for i in range(rotors):
        estimate_out[i] = 0.0 if state[flags + i] > 0.0 else 1.0
    apply_told(p, state, rotors, dt, estimate_out)
    constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    remember_command(section(p, THRUST_MIN), section(p, THRUST_MAX), state, thrust_out)


class FdiAllocator(KernelAllocator, StatelessAllocator):
    """Residual-based detection and isolation of a failed rotor, then constrained allocation without it. Its state
    row: the observer's filters and last command, the detection timers (N, s) and the declared flags (N)."""

    name = "fdi"
    function = fdi_kernel

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float,
                 motor_time_constants: np.ndarray, settings: DetectorSettings) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        values = self._detector_values(weights, thrust_min, thrust_max, mass, inertia, gravity, motor_time_constants,
                                       settings)
        self._values, self._row = values, ROW
        self._use(ROW.pack(values), np.zeros(state_size(self.rotor_count)))

    def _detector_values(self, weights: np.ndarray, thrust_min: np.ndarray, thrust_max: np.ndarray, mass: float,
                         inertia: np.ndarray, gravity: float, motor_time_constants: np.ndarray,
                         settings: DetectorSettings) -> dict[str, object]:
        """The sections of `ROW` (the observer's and the detector's), for this allocator and those extending it;
        keeps `settings` after checking them against N."""
        rotors = self.rotor_count
        if settings.max_failures > rotors:
            raise ValueError(f"max_failures must be at most the vehicle's {rotors} rotors, got {settings.max_failures}")
        self.settings = settings
        values = observing_values(self.allocation_matrix, self.allocation_inverse, weights, thrust_min, thrust_max,
                                  mass, inertia, gravity, settings.filter_time,
                                  np.broadcast_to(motor_time_constants, (rotors,)))
        values["detector"] = [settings.threshold, settings.delay, settings.warm_up, float(settings.max_failures)]
        values["told"] = np.zeros(0)
        return values

    def tell(self, told: list[tuple[int, float, float, float]]) -> None:
        """Tell the detector of faults it need not find (`detected = true`): (rotor index 0…N−1, start s, end s,
        effectiveness) each; the row is packed again with them (and the state reset)."""
        self._values["told"] = np.asarray(told, dtype=np.float64).ravel()
        self._use(self._row.pack(self._values), self._initial)
