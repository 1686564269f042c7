"""PX4's multicopter rate controller, release v1.12.3: `src/modules/mc_rate_control/RateControl/RateControl.cpp`,
run by `MulticopterRateControl.cpp` on every gyro sample.

    torque = P∘e + I_int − D∘ω̇ + FF∘ω_sp,   e = ω_sp − ω          (normalised: actuator_controls_0[0..2])

with P = K·MC_ROLLRATE_P, I = K·MC_ROLLRATE_I, D = K·MC_ROLLRATE_D (the K form of the module), FF = MC_ROLLRATE_FF
(and PITCH, YAW). ω (rad/s, body FRD) is `vehicle_angular_velocity`, ω̇ (rad/s²) `vehicle_angular_acceleration`
(the sensors module's filtered derivative). After the torque is computed the integrator moves, unless landed:

    I_int += f·I·e·dt,   f = max(0, 1 − (e / 400°/s)²),

with e clipped to ≤ 0 (≥ 0) on an axis the mixer reports saturated positive (negative), and I_int clamped to
±MC_RR_INT_LIM (MC_PR_INT_LIM, MC_YR_INT_LIM). dt is the time between gyro samples, clamped to [0.125, 20] ms.
"""

import math

import numpy as np
from numba import njit

#: The gains row: P, I, D, FF (3 each, roll pitch yaw), then the integrator limits (3).
G_P, G_I, G_D, G_FF, G_LIMIT = 0, 3, 6, 9, 12
GAINS_SIZE = 15
#: The rate error at which the integrator's factor reaches zero (rad/s): 400°/s.
I_FACTOR_RATE = math.radians(400.0)
#: PX4's bounds on the loop's dt (s).
DT_MIN, DT_MAX = 0.000125, 0.02
#: Saturation flags the mixer hands back, in this order (1.0: saturated).
ROLL_POS, PITCH_POS, YAW_POS, ROLL_NEG, PITCH_NEG, YAW_NEG = range(6)


def rate_gains(parameters: dict[str, float]) -> np.ndarray:
    """The gains row from PX4's parameters (`MC_ROLLRATE_P` …, K form)."""
    gains = np.empty(GAINS_SIZE)
    for i, (axis, limit) in enumerate((("ROLLRATE", "MC_RR_INT_LIM"), ("PITCHRATE", "MC_PR_INT_LIM"),
                                       ("YAWRATE", "MC_YR_INT_LIM"))):
        k = parameters[f"MC_{axis}_K"]
        gains[G_P + i] = k * parameters[f"MC_{axis}_P"]
        gains[G_I + i] = k * parameters[f"MC_{axis}_I"]
        gains[G_D + i] = k * parameters[f"MC_{axis}_D"]
        gains[G_FF + i] = parameters[f"MC_{axis}_FF"]
        gains[G_LIMIT + i] = parameters[limit]
    return gains


@njit(cache=True, _nrt=False)
def loop_dt(now_us: float, last_us: float) -> float:
    """The rate loop's dt (s) between two gyro sample times (µs), clamped as PX4 clamps it."""
    return min(max((now_us - last_us) * 1e-6, DT_MIN), DT_MAX)


@njit(cache=True, _nrt=False)
def rate_control_update(rate: np.ndarray, rate_setpoint: np.ndarray, angular_acceleration: np.ndarray, dt: float,
                        landed: bool, gains: np.ndarray, saturation: np.ndarray, integral: np.ndarray,
                        torque_out: np.ndarray) -> None:
    """One step of RateControl::update: the normalised torque (3) from the integrator as it was, then the
    integrator's step (in place). rate, rate_setpoint (rad/s), angular_acceleration (rad/s²): body FRD."""
    for i in range(3):
        error = rate_setpoint[i] - rate[i]
        torque_out[i] = (gains[G_P + i] * error + integral[i] - gains[G_D + i] * angular_acceleration[i]
                         + gains[G_FF + i] * rate_setpoint[i])
    if landed:
        return
    for i in range(3):
        error = rate_setpoint[i] - rate[i]
        if saturation[i] != 0.0:  # prevent further positive saturation
            error = min(error, 0.0)
        if saturation[3 + i] != 0.0:
            error = max(error, 0.0)
        factor = error / I_FACTOR_RATE
        factor = max(0.0, 1.0 - factor * factor)
        value = integral[i] + factor * gains[G_I + i] * error * dt
        if math.isfinite(value):
            limit = gains[G_LIMIT + i]
            integral[i] = min(max(value, -limit), limit)
