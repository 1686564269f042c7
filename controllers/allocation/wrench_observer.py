"""The wrench the rotors actually produced, observed from the measured state, for allocators that estimate or
detect faults (rls, fdi).

A first-order filter H(s) = 1/(τs + 1) gives derivatives without differentiating noise (H[v̇] = (v − v_f)/τ with
v_f = H[v]), so that

    y = [ Rᵀ m (H[v̇] + g e₃) ;  J H[ω̇] + ω × Jω ]   ≈   B diag(H[u]) Λ,

where u is the thrust the rotors deliver before a fault scales it (with an IMU in the loop, `measured` of 16
with [15] = 1, the force is m H[f] from its specific force f at the centre of mass, body frame, instead of the
velocity's derivative): the clipped commands through the motor lag τ_m
(the model's actuator dynamics). Both sides pass through the same filter, so y and B diag(H[u]) Λ match in time.

Parameter section `observer` (after the constrained allocation's row, constrained.ROW): m, J (9, row-major), g, τ,
then τ_m of each rotor (N). State block (from 0): H[v] (3), H[ω] (3), u (N), H[u] (N), the last command (N), the
clock (s): `observer_state_size(N)` floats, offsets from `motor_at` and the functions beside it.
"""

import numpy as np
from numba import njit

from ..kinematics import rotation_entries
from .constrained import ROW as CONSTRAINED_ROW
from .constrained import allocation_values

MASS, INERTIA, GRAVITY, FILTER_TIME, MOTOR_TIME = 0, 1, 10, 11, 12
VELOCITY_FILTERED, RATE_FILTERED, MOTOR = 0, 3, 6
#: An observing allocator's row: the constrained allocation's sections, then the observer's.
ROW = CONSTRAINED_ROW.then("observer")
OBSERVER = ROW.index("observer")


@njit(cache=True)
def motor_filtered_at(rotors: int) -> int:
    """Offset of H[u] (N) in the state block."""
    return MOTOR + rotors


@njit(cache=True)
def command_at(rotors: int) -> int:
    """Offset of the last command (N) in the state block."""
    return MOTOR + 2 * rotors


@njit(cache=True)
def clock_at(rotors: int) -> int:
    """Offset of the clock (s) in the state block."""
    return MOTOR + 3 * rotors


def observer_state_size(rotors: int) -> int:
    """Floats of the observer's state block."""
    return MOTOR + 3 * rotors + 1


def observer_parameters(mass: float, inertia: np.ndarray, gravity: float, filter_time: float,
                        motor_time_constants: np.ndarray) -> np.ndarray:
    """The observer's parameter section: [m (kg), J (9, kg·m²), g (m/s²), τ (s), τ_m of each rotor (s)]."""
    return np.array([mass, *np.asarray(inertia, dtype=np.float64).ravel(), gravity, filter_time,
                     *np.asarray(motor_time_constants, dtype=np.float64)])


def observing_values(allocation_matrix: np.ndarray, allocation_inverse: np.ndarray, weights: np.ndarray,
                     thrust_min: np.ndarray, thrust_max: np.ndarray, mass: float, inertia: np.ndarray,
                     gravity: float, filter_time: float, motor_time_constants: np.ndarray) -> dict[str, object]:
    """The sections of `ROW`: the row of an allocator that observes the wrench and then allocates within the limits
    (rls, fdi), which append their own sections."""
    values = allocation_values(allocation_matrix, allocation_inverse, weights, thrust_min, thrust_max)
    values["observer"] = observer_parameters(mass, inertia, gravity, filter_time, motor_time_constants)
    return values


@njit(cache=True)
def observe_wrench(dt: float, p: np.ndarray, s: np.ndarray, measured: np.ndarray, rotors: int) -> tuple:
    """Advance the filters by one control step and return y (6-tuple: body force N, moment N·m). p: the parameter
    section, s: the state block, measured: position, world velocity, ZYX Euler angles, body rates. The regressor's
    filtered thrusts H[u] are then s[motor_filtered_at(N):][:N]."""
    clock = clock_at(rotors)
    filtered = motor_filtered_at(rotors)
    command = command_at(rotors)
    if s[clock] == 0.0:
        for i in range(3):
            s[VELOCITY_FILTERED + i] = measured[3 + i]
            s[RATE_FILTERED + i] = measured[9 + i]
    tau = p[FILTER_TIME]
    alpha = dt / tau
    for i in range(rotors):
        lag = p[MOTOR_TIME + i]
        motor = min(dt / lag, 1.0) if lag > 0.0 else 1.0
        s[MOTOR + i] += motor * (s[command + i] - s[MOTOR + i])
        s[filtered + i] += alpha * (s[MOTOR + i] - s[filtered + i])
    r = rotation_entries(measured[6], measured[7], measured[8])
    mass = p[MASS]
    inertial = measured.shape[0] >= 16 and measured[15] == 1.0
    if inertial:  # the IMU's specific force (body frame), through the same first-order filter as the thrusts
        if s[clock] == 0.0:
            for i in range(3):
                s[VELOCITY_FILTERED + i] = measured[12 + i]
        for i in range(3):
            s[VELOCITY_FILTERED + i] += alpha * (measured[12 + i] - s[VELOCITY_FILTERED + i])
        force = (mass * s[VELOCITY_FILTERED], mass * s[VELOCITY_FILTERED + 1], mass * s[VELOCITY_FILTERED + 2])
    else:  # Rᵀ m (H[v̇] + g e₃), H[v̇] = (v − H[v]) / τ
        fx = mass * (measured[3] - s[VELOCITY_FILTERED]) / tau
        fy = mass * (measured[4] - s[VELOCITY_FILTERED + 1]) / tau
        fz = mass * ((measured[5] - s[VELOCITY_FILTERED + 2]) / tau + p[GRAVITY])
        force = (r[0] * fx + r[3] * fy + r[6] * fz, r[1] * fx + r[4] * fy + r[7] * fz,
                 r[2] * fx + r[5] * fy + r[8] * fz)
        for i in range(3):
            s[VELOCITY_FILTERED + i] += alpha * (measured[3 + i] - s[VELOCITY_FILTERED + i])
    w0, w1, w2 = measured[9], measured[10], measured[11]
    d0 = (w0 - s[RATE_FILTERED]) / tau
    d1 = (w1 - s[RATE_FILTERED + 1]) / tau
    d2 = (w2 - s[RATE_FILTERED + 2]) / tau
    j = p[INERTIA:INERTIA + 9]
    h0, h1, h2 = j[0] * w0 + j[1] * w1 + j[2] * w2, j[3] * w0 + j[4] * w1 + j[5] * w2, j[6] * w0 + j[7] * w1 + j[8] * w2
    for i in range(3):
        s[RATE_FILTERED + i] += alpha * (measured[9 + i] - s[RATE_FILTERED + i])
    s[clock] += dt
    return (
        force[0], force[1], force[2],
        j[0] * d0 + j[1] * d1 + j[2] * d2 + w1 * h2 - w2 * h1,
        j[3] * d0 + j[4] * d1 + j[5] * d2 + w2 * h0 - w0 * h2,
        j[6] * d0 + j[7] * d1 + j[8] * d2 + w0 * h1 - w1 * h0,
    )


@njit(cache=True)
def remember_command(limits_min: np.ndarray, limits_max: np.ndarray, s: np.ndarray, thrust: np.ndarray) -> None:
    """Keep this step's command, clipped to the thrust limits as the actuators clip it, for the next step's u."""
    command = command_at(thrust.shape[0])
    for i in range(thrust.shape[0]):
        s[command + i] = min(max(thrust[i], limits_min[i]), limits_max[i])

