"""The wrench the rotors actually produced, observed from the measured state, for allocators that estimate or
detect faults (rls, fdi).

A first-order filter H(s) = 1/(τs + 1) gives derivatives without differentiating noise (H[v̇] = (v − v_f)/τ with
v_f = H[v]), so that

    y = [ Rᵀ m (H[v̇] + g e₃) ;  J H[ω̇] + ω × Jω ]   ≈   B diag(H[u]) Λ,

where u is the thrust the rotors deliver before a fault scales it: the clipped commands through the motor lag τ_m
(the model's actuator dynamics). Both sides pass through the same filter, so y and B diag(H[u]) Λ match in time.

Parameter block (OBSERVER_PARAMETERS at `at`): m, J (9, row-major), g, τ, τ_m.
State block (OBSERVER_STATE at 0): H[v] (3), H[ω] (3), u (6), H[u] (6), the last command (6), the clock (s).
"""

import numpy as np
from numba import njit

from ..kinematics import rotation_entries
from .constrained import ALLOCATION_PARAMETERS, allocation_parameters

OBSERVER_PARAMETERS = 13
MASS, INERTIA, GRAVITY, FILTER_TIME, MOTOR_TIME = 0, 1, 10, 11, 12
VELOCITY_FILTERED, RATE_FILTERED, MOTOR, MOTOR_FILTERED, COMMAND, CLOCK = 0, 3, 6, 12, 18, 24
OBSERVER_STATE = 25
#: An observing allocator's parameter row: the constrained allocation's, the observer block at OBSERVER, then its
#: own parameters from OWN.
OBSERVER = ALLOCATION_PARAMETERS
OWN = OBSERVER + OBSERVER_PARAMETERS


def observer_parameters(mass: float, inertia: np.ndarray, gravity: float, filter_time: float,
                        motor_time_constant: float) -> np.ndarray:
    """The observer's parameter block: [m (kg), J (9, kg·m²), g (m/s²), τ (s), τ_m (s)]."""
    return np.array([mass, *np.asarray(inertia, dtype=np.float64).ravel(), gravity, filter_time,
                     motor_time_constant])


def observing_row(allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                  thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float, filter_time: float,
                  motor_time_constant: float, own: list[float]) -> np.ndarray:
    """[constrained allocation row (`allocation_parameters`), observer block, `own`]: the row of an allocator that
    observes the wrench and then allocates within the limits (rls, fdi)."""
    return np.concatenate([allocation_parameters(allocation_matrix, weights, thrust_min, thrust_max),
                           observer_parameters(mass, inertia, gravity, filter_time, motor_time_constant), own])


@njit(cache=True)
def observe_wrench(dt: float, p: np.ndarray, s: np.ndarray, measured: np.ndarray) -> tuple:
    """Advance the filters by one control step and return y (6-tuple: body force N, moment N·m). p: the parameter
    block, s: the state block, measured: position, world velocity, ZYX Euler angles, body rates. The regressor's
    filtered thrusts H[u] are then s[MOTOR_FILTERED:MOTOR_FILTERED + 6]."""
    if s[CLOCK] == 0.0:
        for i in range(3):
            s[VELOCITY_FILTERED + i] = measured[3 + i]
            s[RATE_FILTERED + i] = measured[9 + i]
    tau = p[FILTER_TIME]
    alpha = dt / tau
    motor = min(dt / p[MOTOR_TIME], 1.0) if p[MOTOR_TIME] > 0.0 else 1.0
    for i in range(6):
        s[MOTOR + i] += motor * (s[COMMAND + i] - s[MOTOR + i])
        s[MOTOR_FILTERED + i] += alpha * (s[MOTOR + i] - s[MOTOR_FILTERED + i])
    r = rotation_entries(measured[6], measured[7], measured[8])
    mass = p[MASS]
    fx = mass * (measured[3] - s[VELOCITY_FILTERED]) / tau
    fy = mass * (measured[4] - s[VELOCITY_FILTERED + 1]) / tau
    fz = mass * ((measured[5] - s[VELOCITY_FILTERED + 2]) / tau + p[GRAVITY])
    w0, w1, w2 = measured[9], measured[10], measured[11]
    d0 = (w0 - s[RATE_FILTERED]) / tau
    d1 = (w1 - s[RATE_FILTERED + 1]) / tau
    d2 = (w2 - s[RATE_FILTERED + 2]) / tau
    j = p[INERTIA:INERTIA + 9]
    h0, h1, h2 = j[0] * w0 + j[1] * w1 + j[2] * w2, j[3] * w0 + j[4] * w1 + j[5] * w2, j[6] * w0 + j[7] * w1 + j[8] * w2
    for i in range(3):
        s[VELOCITY_FILTERED + i] += alpha * (measured[3 + i] - s[VELOCITY_FILTERED + i])
        s[RATE_FILTERED + i] += alpha * (measured[9 + i] - s[RATE_FILTERED + i])
    s[CLOCK] += dt
    return (
        r[0] * fx + r[3] * fy + r[6] * fz,
        r[1] * fx + r[4] * fy + r[7] * fz,
        r[2] * fx + r[5] * fy + r[8] * fz,
        j[0] * d0 + j[1] * d1 + j[2] * d2 + w1 * h2 - w2 * h1,
        j[3] * d0 + j[4] * d1 + j[5] * d2 + w2 * h0 - w0 * h2,
        j[6] * d0 + j[7] * d1 + j[8] * d2 + w0 * h1 - w1 * h0,
    )


@njit(cache=True)
def remember_command(p_limits_min: np.ndarray, p_limits_max: np.ndarray, s: np.ndarray,
                     thrust: np.ndarray) -> None:
    """Keep this step's command, clipped to the thrust limits as the actuators clip it, for the next step's u."""
    for i in range(6):
        s[COMMAND + i] = min(max(thrust[i], p_limits_min[i]), p_limits_max[i])
