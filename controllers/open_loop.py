"""Open-loop motor tests: a schedule of rotor thrusts (or speeds) instead of a control law, for system
identification and for checking the motor model against a test stand's data.

The controller writes no wrench (W_des = 0, ξ = 0, V₀ = 0); its allocator commands row k of the schedule from
times[k] (s) on, until the next row's time; before times[0] the rotors hold `initial` (N, the hover thrust). A
schedule of rotor speeds ω (rad/s) is converted to thrust commands k_T ω² here, and the rotor stage converts them
back (√(f/k_T)), so a rotor-speed motor is asked for exactly ω (within its speed limits).
"""

import numpy as np
from numba import njit

from .kernel import KernelSpec

#: The tracking errors an open-loop flight logs: none of its own (the position error against the reference).
OPEN_LOOP_ERROR_FIELDS = (("position_error", 3),)


@njit(cache=True, _nrt=False)
def open_loop_control(state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray,
                      wrench_out: np.ndarray, xi_out: np.ndarray, errors_out: np.ndarray) -> float:
    """No wrench and no adaptation signal; the position error e_x = X_d − X (m, world) for the log."""
    for i in range(6):
        wrench_out[i] = 0.0
        xi_out[i] = 0.0
    for i in range(3):
        errors_out[i] = reference[i] - state[i]
    return 0.0


class OpenLoopController:
    """The controller half of an open-loop test (its allocator, `allocator()`, holds the schedule)."""

    name = "open_loop"
    error_fields = OPEN_LOOP_ERROR_FIELDS

    def __init__(self, times: np.ndarray, thrusts: np.ndarray, initial: np.ndarray) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.thrusts = np.asarray(thrusts, dtype=np.float64)
        self.initial = np.asarray(initial, dtype=np.float64)
        if self.times.ndim != 1 or self.times.size < 1:
            raise ValueError("times must be a list of at least one time (s)")
        if self.thrusts.shape != (self.times.size, self.initial.size):
            raise ValueError(f"the schedule needs one row of {self.initial.size} per time, got shape "
                             f"{self.thrusts.shape}")
        if not np.all(np.diff(self.times) > 0.0):
            raise ValueError("times must increase")

    def compute(self, state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, wrench_out: np.ndarray,
                adaptation_signal_out: np.ndarray, errors_out: np.ndarray) -> float:
        """W_des = 0, ξ = 0; returns V₀ = 0."""
        return open_loop_control(state, rotation, reference, np.empty(0), wrench_out, adaptation_signal_out,
                                 errors_out)

    def kernel(self) -> KernelSpec:
        return KernelSpec(open_loop_control, np.empty(0))

    def allocator(self) -> "OpenLoopAllocator":
        """The allocator that plays the schedule."""
        return OpenLoopAllocator(self.times, self.thrusts, self.initial)


@njit(cache=True)
def open_loop_allocate(wrench: np.ndarray, xi: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
                       effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray,
                       estimate_out: np.ndarray) -> None:
    """p = [K, times (K), initial (N), rows (K×N)]; state = [control steps so far]. Writes the row of the latest
    time ≤ t = steps · dt (the initial thrusts before the first), Λ̂ = NaN."""
    n = thrust_out.shape[0]
    count = int(p[0])
    t = state[0] * dt
    row = -1
    for k in range(count):
        if p[1 + k] <= t + 1e-9 * dt:  # a time on the control grid counts as reached
            row = k
    at = 1 + count + n + row * n if row >= 0 else 1 + count
    for i in range(n):
        thrust_out[i] = p[at + i]
        estimate_out[i] = np.nan
    state[0] += 1.0


class OpenLoopAllocator:
    """Plays the open-loop schedule: thrust commands (N) per rotor from each time on."""

    name = "open_loop"
    has_estimate = False
    knows_effectiveness = False

    def __init__(self, times: np.ndarray, thrusts: np.ndarray, initial: np.ndarray) -> None:
        self.parameters = np.concatenate([[times.size], times, initial, thrusts.ravel()]).astype(np.float64)
        self.state = np.zeros(1)

    def reset(self) -> None:
        self.state[:] = 0.0

    def allocate(self, wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, thrust_out: np.ndarray,
                 estimate_out: np.ndarray) -> None:
        """The schedule's thrusts now; advances its clock by one control step."""
        open_loop_allocate(wrench_desired, adaptation_signal, dt, self.parameters, self.state, np.empty(0),
                           np.empty(12), thrust_out, estimate_out)

    def internal_state(self) -> np.ndarray:
        return np.empty(0)

    def kernel(self) -> KernelSpec:
        # the clock lives at the tail of the parameter row's copy: the state the log shows stays empty
        return KernelSpec(open_loop_allocate_logged, np.concatenate([self.parameters, [0.0]]), np.empty(0))


@njit(cache=True, _nrt=False)
def open_loop_allocate_logged(wrench: np.ndarray, xi: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
                              effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray,
                              estimate_out: np.ndarray) -> None:
    """open_loop_allocate with its step counter in the last entry of p (restarted with the row at every run)."""
    open_loop_allocate(wrench, xi, dt, p[:-1], p[-1:], effectiveness, measured, thrust_out, estimate_out)
