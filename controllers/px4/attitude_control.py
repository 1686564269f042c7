"""PX4's multicopter attitude controller, release v1.12.3: `src/modules/mc_att_control/AttitudeControl/
AttitudeControl.cpp`, run by `mc_att_control_main.cpp` on every `vehicle_attitude` update.

Quaternions are PX4's: (w, x, y, z), Hamilton, rotating the body frame (FRD) to the world frame (NED). The tilt is
corrected first: the reduced setpoint q_red turns the body's z axis onto the setpoint's by the shortest rotation;
the remaining yaw is then scaled by the yaw weight w (`MC_YAW_WEIGHT`), and

    ω_sp = K ∘ 2 sgn(q_e,w) q_e,xyz,   q_e = q⁻¹ q_d',
    q_d' = q_red · (cos(w·acos q_mix,w), 0, 0, sin(w·asin q_mix,z)),   q_mix = q_red⁻¹ q_d,

with K = (MC_ROLL_P, MC_PITCH_P, MC_YAW_P / w), plus the yaw rate feed-forward (`yaw_sp_move_rate`, about the
world's z axis) and the rate limits (MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX, in °/s).
"""

import math

import numpy as np
from numba import njit

#: The gains row: K (3), the rate limits (3, rad/s), the yaw weight.
A_GAIN, A_RATE_LIMIT, A_YAW_WEIGHT = 0, 3, 6
ATTITUDE_SIZE = 7
FLT_EPSILON = 1.1920929e-07


def attitude_gains(parameters: dict[str, float]) -> np.ndarray:
    """The gains row from PX4's parameters (AttitudeControl::setProportionalGain: the yaw gain divided by the yaw
    weight, the weight clamped to [0, 1])."""
    weight = min(max(parameters["MC_YAW_WEIGHT"], 0.0), 1.0)
    row = np.empty(ATTITUDE_SIZE)
    row[A_GAIN:A_GAIN + 3] = (parameters["MC_ROLL_P"], parameters["MC_PITCH_P"], parameters["MC_YAW_P"])
    if weight > 1e-4:
        row[A_GAIN + 2] /= weight
    row[A_RATE_LIMIT:A_RATE_LIMIT + 3] = np.radians([parameters["MC_ROLLRATE_MAX"], parameters["MC_PITCHRATE_MAX"],
                                                    parameters["MC_YAWRATE_MAX"]])
    row[A_YAW_WEIGHT] = weight
    return row


@njit(cache=True, inline="always")
def _multiply(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a b."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, inline="always")
def _z_axis(q0, q1, q2, q3):
    """The third column of the rotation (PX4's dcm_z): the body's z axis in the world frame."""
    return 2.0 * (q0 * q2 + q1 * q3), 2.0 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3


@njit(cache=True, inline="always")
def _canonical(q0, q1, q2, q3):
    """The quaternion with its first non-zero component positive (matrix::Quaternion::canonical)."""
    for value in (q0, q1, q2, q3):
        if abs(value) > FLT_EPSILON:
            s = 1.0 if value > 0.0 else -1.0
            return q0 * s, q1 * s, q2 * s, q3 * s
    return 0.0, 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _between(s0, s1, s2, d0, d1, d2):
    """The shortest rotation from the vector s to d (matrix::Quaternion(src, dst), eps 1e-5)."""
    c0, c1, c2 = s1 * d2 - s2 * d1, s2 * d0 - s0 * d2, s0 * d1 - s1 * d0
    dot = s0 * d0 + s1 * d1 + s2 * d2
    if math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) < 1e-5 and dot < 0.0:
        a0, a1, a2 = abs(s0), abs(s1), abs(s2)
        if a0 < a1:
            e = (1.0, 0.0, 0.0) if a0 < a2 else (0.0, 0.0, 1.0)
        else:
            e = (0.0, 1.0, 0.0) if a1 < a2 else (0.0, 0.0, 1.0)
        c0, c1, c2 = s1 * e[2] - s2 * e[1], s2 * e[0] - s0 * e[2], s0 * e[1] - s1 * e[0]
        w = 0.0
    else:
        w = dot + math.sqrt((s0 * s0 + s1 * s1 + s2 * s2) * (d0 * d0 + d1 * d1 + d2 * d2))
    norm = math.sqrt(w * w + c0 * c0 + c1 * c1 + c2 * c2)
    return w / norm, c0 / norm, c1 / norm, c2 / norm


@njit(cache=True, _nrt=False)
def attitude_control_update(q: np.ndarray, q_setpoint: np.ndarray, yawspeed_setpoint: float, gains: np.ndarray,
                            rates_out: np.ndarray) -> None:
    """AttitudeControl::update: the body rate setpoint (rad/s, FRD) from the attitude q and its setpoint (both
    normalised here, as mc_att_control does) and the yaw rate feed-forward (rad/s about world z; NaN: none)."""
    n = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    q0, q1, q2, q3 = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    n = math.sqrt(q_setpoint[0] ** 2 + q_setpoint[1] ** 2 + q_setpoint[2] ** 2 + q_setpoint[3] ** 2)
    d0, d1, d2, d3 = q_setpoint[0] / n, q_setpoint[1] / n, q_setpoint[2] / n, q_setpoint[3] / n
    ez = _z_axis(q0, q1, q2, q3)
    ezd = _z_axis(d0, d1, d2, d3)
    r0, r1, r2, r3 = _between(ez[0], ez[1], ez[2], ezd[0], ezd[1], ezd[2])
    if abs(r1) > 1.0 - 1e-5 or abs(r2) > 1.0 - 1e-5:
        r0, r1, r2, r3 = d0, d1, d2, d3  # the thrust axes opposite: full attitude control
    else:
        r0, r1, r2, r3 = _multiply(r0, r1, r2, r3, q0, q1, q2, q3)  # into a world-frame reduced setpoint
    m0, m1, m2, m3 = _multiply(r0, -r1, -r2, -r3, d0, d1, d2, d3)  # q_mix = q_red⁻¹ q_d
    m0, m1, m2, m3 = _canonical(m0, m1, m2, m3)
    m0 = min(max(m0, -1.0), 1.0)
    m3 = min(max(m3, -1.0), 1.0)
    weight = gains[A_YAW_WEIGHT]
    d0, d1, d2, d3 = _multiply(r0, r1, r2, r3, math.cos(weight * math.acos(m0)), 0.0, 0.0,
                               math.sin(weight * math.asin(m3)))
    e0, e1, e2, e3 = _multiply(q0, -q1, -q2, -q3, d0, d1, d2, d3)  # q_e = q⁻¹ q_d
    e0, e1, e2, e3 = _canonical(e0, e1, e2, e3)
    rates_out[0] = 2.0 * e1 * gains[A_GAIN]
    rates_out[1] = 2.0 * e2 * gains[A_GAIN + 1]
    rates_out[2] = 2.0 * e3 * gains[A_GAIN + 2]
    if math.isfinite(yawspeed_setpoint):  # the world z axis in the body frame (q⁻¹'s dcm_z) times the yaw rate
        zb = _z_axis(q0, -q1, -q2, -q3)
        for i in range(3):
            rates_out[i] += zb[i] * yawspeed_setpoint
    for i in range(3):
        limit = gains[A_RATE_LIMIT + i]
        rates_out[i] = min(max(rates_out[i], -limit), limit)
