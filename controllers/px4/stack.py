"""PX4's multicopter stack as one controller of the testbed (`[controller] type = "px4"`): the position P and
velocity PID loop, the attitude loop and the rate loop of PX4 v1.12.3 (position_control.py, attitude_control.py,
rate_control.py), each at its own rate, on the state the scenario's estimator gives, and the v1.12.3 mixer's
saturation fed back to the rate loop's integrator.

Frames: the testbed's state (world x, y, z up; body FLU) is turned by π about x into PX4's NED and FRD; the
references likewise (yaw → −yaw). The stack's output is PX4's normalised controls c = (roll, pitch, yaw torque,
thrust) (actuator_controls_0), handed to the allocation in ξ[0:4] (the `px4_mixer` allocation mixes them as
PX4's mixer does), and the body wrench they ask for, W_des = B diag(T_max) M c (B the allocation matrix, M the
mixer's normalised rotor table), which any other allocation (`prioritized`: PX4's control_allocator) takes.

Loop rates: the rate loop runs at every control step (PX4 runs it on each gyro sample, IMU_GYRO_RATEMAX), the
attitude loop at `attitude_rate` and the position loop at `position_rate` (a rate that does not divide the control
rate keeps its mean). The rate loop's D term reads the derivative of the body rate through PX4's second-order
low-pass at IMU_DGYRO_CUTOFF (math::LowPassFilter2p); the velocity loop's D term the velocity's difference over
the position loop's period. The hover thrust is MPC_THR_HOVER (PX4's hover-thrust estimator is not here).
"""

import math

import numpy as np
from numba import njit

from ..kernel import RowLayout, due, section
from .attitude_control import attitude_control_update
from .mixer import SATURATION_SIZE, mix
from .position_control import position_velocity_control, quaternion_of_rotation, thrust_to_attitude
from .rate_control import rate_control_update

ROW = RowLayout.of("settings", "position", "limits", "attitude", "rate", "filter", "mixer", "map", "state",
                   "scratch")
SETTINGS, POSITION, LIMITS, ATTITUDE, RATE, FILTER, MIXER, MAP, STATE, SCRATCH = range(10)
#: settings: the control period (s), the position and attitude loops' rate increments (f Δt), the hover thrust,
#: THR_MDL_FAC, MC_AIRMODE.
T_DT, T_POSITION, T_ATTITUDE, T_HOVER, T_FACTOR, T_AIRMODE = range(6)
SETTINGS_SIZE = 6
#: state: step counter, started, velocity integrator (3), rate integrator (3), q_d (4), thrust vector (3, NED),
#: rate setpoint (3), previous body rate (3), the low-pass's two delays (3 + 3), previous velocity (3), the
#: mixer's saturation (6), the controls (4), the yaw rate setpoint, the last position step, the collective.
(S_K, S_STARTED, S_VEL_INT, S_RATE_INT, S_QD, S_THRUST, S_RATES_SP, S_OMEGA_PREV, S_DELAY1, S_DELAY2, S_VEL_PREV,
 S_SATURATION, S_CONTROLS, S_YAWSPEED, S_LAST_POSITION, S_COLLECTIVE) = (
    0, 1, 2, 5, 8, 12, 15, 18, 21, 24, 27, 30, 36, 40, 41, 42)
STATE_SIZE = 43
#: error columns: position (3, world), velocity (3, world), the body rate error (3, FLU).
ERROR_FIELDS = (("position_error", 3), ("velocity_error", 3), ("angular_velocity_error", 3))


def lowpass_coefficients(sample_rate: float, cutoff: float) -> np.ndarray:
    """math::LowPassFilter2p's b0, b1, b2, a1, a2 (the cut-off clamped to [5 Hz, half the sample rate])."""
    cutoff = min(max(cutoff, 5.0), sample_rate / 2.0)
    ohm = math.tan(math.pi / (sample_rate / cutoff))
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    return np.array([b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / c,
                     (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c])


@njit(cache=True, _nrt=False)
def px4_kernel(measured: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray,
               wrench_out: np.ndarray, xi_out: np.ndarray, errors_out: np.ndarray) -> float:
    """One control step of the stack (see the module). p: `ROW`, its state section moving in place."""
    settings, gains, limits = section(p, SETTINGS), section(p, POSITION), section(p, LIMITS)
    attitude_gains, rate_gains, lowpass = section(p, ATTITUDE), section(p, RATE), section(p, FILTER)
    rotors, wrench_map, s, scratch = section(p, MIXER), section(p, MAP), section(p, STATE), section(p, SCRATCH)
    dt = settings[T_DT]
    k = int(s[S_K])
    position, velocity, q, omega = scratch[0:3], scratch[3:6], scratch[6:10], scratch[10:13]
    for i in range(3):  # FLU / z up → FRD / NED: (x, y, z) → (x, −y, −z)
        sign = 1.0 if i == 0 else -1.0
        position[i] = sign * measured[i]
        velocity[i] = sign * measured[3 + i]
        omega[i] = sign * measured[9 + i]
    r = rotation  # R_NED←FRD = P R P, P = diag(1, −1, −1)
    quaternion_of_rotation(r[0, 0], -r[0, 1], -r[0, 2], -r[1, 0], r[1, 1], r[1, 2], -r[2, 0], r[2, 1], r[2, 2], q)
    first = s[S_STARTED] == 0.0
    if first:
        for i in range(3):
            s[S_VEL_PREV + i] = velocity[i]
            s[S_OMEGA_PREV + i] = omega[i]
        s[S_STARTED] = 1.0
    if first or due(k, settings[T_POSITION]):
        elapsed = dt * max(1.0, k - s[S_LAST_POSITION]) if not first else dt
        derivative, setpoint = scratch[13:16], scratch[16:25]
        for i in range(3):
            sign = 1.0 if i == 0 else -1.0
            derivative[i] = 0.0 if first else (velocity[i] - s[S_VEL_PREV + i]) / elapsed
            s[S_VEL_PREV + i] = velocity[i]
            setpoint[i] = sign * reference[i]
            setpoint[3 + i] = sign * reference[3 + i]
            setpoint[6 + i] = sign * reference[6 + i]
        thrust = s[S_THRUST:S_THRUST + 3]
        position_velocity_control(position, velocity, derivative, setpoint[0:3], setpoint[3:6], setpoint[6:9],
                                  gains, limits, settings[T_HOVER], elapsed, s[S_VEL_INT:S_VEL_INT + 3],
                                  scratch[25:34], thrust)
        s[S_COLLECTIVE] = -thrust_to_attitude(thrust, -reference[11], s[S_QD:S_QD + 4])
        s[S_YAWSPEED] = -reference[14]
        s[S_LAST_POSITION] = k
    if first or due(k, settings[T_ATTITUDE]):
        attitude_control_update(q, s[S_QD:S_QD + 4], s[S_YAWSPEED], attitude_gains, s[S_RATES_SP:S_RATES_SP + 3])
    alpha = scratch[34:37]
    for i in range(3):  # d/dt of the body rate through LowPassFilter2p (direct form II)
        sample = 0.0 if first else (omega[i] - s[S_OMEGA_PREV + i]) / dt
        s[S_OMEGA_PREV + i] = omega[i]
        d0 = sample - s[S_DELAY1 + i] * lowpass[3] - s[S_DELAY2 + i] * lowpass[4]
        alpha[i] = d0 * lowpass[0] + s[S_DELAY1 + i] * lowpass[1] + s[S_DELAY2 + i] * lowpass[2]
        s[S_DELAY2 + i] = s[S_DELAY1 + i]
        s[S_DELAY1 + i] = d0
    controls = s[S_CONTROLS:S_CONTROLS + 4]
    rate_control_update(omega, s[S_RATES_SP:S_RATES_SP + 3], alpha, dt, False, rate_gains,
                        s[S_SATURATION:S_SATURATION + 6], s[S_RATE_INT:S_RATE_INT + 3], controls[0:3])
    controls[3] = s[S_COLLECTIVE]
    n = rotors.shape[0] // 4
    outputs, vector, flags = scratch[37:37 + n], scratch[37 + n:37 + 2 * n], scratch[37 + 2 * n:37 + 2 * n + 10]
    mix(controls, rotors, int(settings[T_AIRMODE]), settings[T_FACTOR], outputs, flags, vector)
    for i in range(6):  # what the rate loop reads at its next run
        s[S_SATURATION + i] = flags[i]
    for i in range(6):
        acc = 0.0
        for j in range(4):
            acc += wrench_map[4 * i + j] * controls[j]
        wrench_out[i] = acc
    for i in range(4):
        xi_out[i] = controls[i]
    xi_out[4] = 0.0
    xi_out[5] = 0.0
    for i in range(3):
        sign = 1.0 if i == 0 else -1.0
        errors_out[i] = reference[i] - measured[i]
        errors_out[3 + i] = reference[3 + i] - measured[3 + i]
        errors_out[6 + i] = sign * s[S_RATES_SP + i] - measured[9 + i]
    s[S_K] = k + 1
    return 0.0


def scratch_size(rotors: int) -> int:
    """Floats of the kernel's scratch section for N rotors."""
    return 37 + 2 * rotors + SATURATION_SIZE


@njit(cache=True, _nrt=False)
def px4_mixer_kernel(wrench: np.ndarray, xi: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
                     effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray,
                     estimate_out: np.ndarray) -> None:
    """The allocation stage as PX4 v1.12.3's mixer: the px4 controller's normalised controls (ξ[0:4]) mixed, then
    each rotor's thrust T_max,i ((1 − f) u + f u²) of its command u ∈ [0, 1] (PX4's thrust model, taken as the
    motor's). p: rotor rows (4N), T_max (N), THR_MDL_FAC, MC_AIRMODE, then scratch (2N + SATURATION_SIZE)."""
    n = thrust_out.shape[0]
    rotors, tmax = p[0:4 * n], p[4 * n:5 * n]
    factor, airmode = p[5 * n], int(p[5 * n + 1])
    scratch = p[5 * n + 2:]
    outputs, vector, flags = scratch[0:n], scratch[n:2 * n], scratch[2 * n:2 * n + SATURATION_SIZE]
    mix(xi[0:4], rotors, airmode, factor, outputs, flags, vector)
    for i in range(n):
        u = (outputs[i] + 1.0) / 2.0
        thrust_out[i] = tmax[i] * ((1.0 - factor) * u + factor * u * u)
        estimate_out[i] = math.nan
