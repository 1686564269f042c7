"""PX4's multicopter position controller, release v1.12.3: the part of `src/modules/mc_pos_control/
PositionControl/PositionControl.cpp` (`_accelerationControl` and the thrust limits of `_velocityControl`) and of
`ControlMath.cpp` (`limitTilt`, `thrustToAttitude`, `bodyzToAttitude`) that turns the acceleration setpoint into
the normalised thrust vector and the attitude setpoint. Frames are PX4's: NED world, FRD body.

    body_z = normalise(−a_x, −a_y, g), tilted at most MPC_TILTMAX_AIR from up;
    T = (a_z h / g − h) / body_z,z, at most −MPC_THR_MIN;      (h: the hover thrust)
    thrust = T body_z, then T_z ≥ −MPC_THR_MAX and |thrust_xy| ≤ √(MPC_THR_MAX² − T_z²);

the attitude setpoint's body z axis is −thrust, its x axis the yaw setpoint's direction made orthogonal to it.
The P position and PID velocity loops before it (with their integrator) are not here yet.
"""

import math

import numpy as np
from numba import njit

from hexarotor.controllers.px4.attitude_control import FLT_EPSILON

#: PX4's CONSTANTS_ONE_G (m/s²).
ONE_G = 9.80665
#: The limits row: MPC_THR_MIN, MPC_THR_MAX, the tilt limit (rad).
L_THRUST_MIN, L_THRUST_MAX, L_TILT = 0, 1, 2
LIMITS_SIZE = 3


def thrust_limits(parameters: dict[str, float]) -> np.ndarray:
    """The limits row from PX4's parameters (MPC_TILTMAX_AIR in degrees)."""
    return np.array([parameters["MPC_THR_MIN"], parameters["MPC_THR_MAX"],
                     math.radians(parameters["MPC_TILTMAX_AIR"])])


@njit(cache=True, _nrt=False)
def limit_tilt(body: np.ndarray, max_angle: float) -> None:
    """ControlMath::limitTilt against the world's z axis (0, 0, 1), in place on the unit vector `body`."""
    dot = body[2]
    angle = min(math.acos(min(max(dot, -1.0), 1.0)), max_angle)
    r0, r1, r2 = body[0], body[1], body[2] - dot
    if r0 * r0 + r1 * r1 + r2 * r2 < FLT_EPSILON:
        r0 = 1.0
    norm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    body[0] = math.sin(angle) * r0 / norm
    body[1] = math.sin(angle) * r1 / norm
    body[2] = math.cos(angle) + math.sin(angle) * r2 / norm


@njit(cache=True, _nrt=False)
def acceleration_to_thrust(acceleration: np.ndarray, hover_thrust: float, limits: np.ndarray,
                           thrust_out: np.ndarray) -> None:
    """PositionControl::_accelerationControl, then the thrust limits of _velocityControl: the normalised thrust
    vector (NED) of an acceleration setpoint (m/s², NED)."""
    z0, z1, z2 = -acceleration[0], -acceleration[1], ONE_G
    norm = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    thrust_out[0], thrust_out[1], thrust_out[2] = z0 / norm, z1 / norm, z2 / norm
    limit_tilt(thrust_out, limits[L_TILT])
    collective = acceleration[2] * (hover_thrust / ONE_G) - hover_thrust
    collective /= thrust_out[2]
    collective = min(collective, -limits[L_THRUST_MIN])
    for i in range(3):
        thrust_out[i] *= collective
    high = limits[L_THRUST_MAX]
    thrust_out[2] = max(thrust_out[2], -high)  # saturate the vertical thrust
    room = high * high - thrust_out[2] * thrust_out[2]
    horizontal_max = math.sqrt(room) if room > 0.0 else 0.0
    horizontal = math.sqrt(thrust_out[0] ** 2 + thrust_out[1] ** 2)
    if horizontal > horizontal_max:
        thrust_out[0] *= horizontal_max / horizontal
        thrust_out[1] *= horizontal_max / horizontal


@njit(cache=True, _nrt=False)
def thrust_to_attitude(thrust: np.ndarray, yaw: float, q_out: np.ndarray) -> float:
    """ControlMath::thrustToAttitude: the attitude setpoint q_d (w, x, y, z; body FRD → NED) whose body z axis
    is −thrust and whose heading is `yaw` (rad); returns the collective thrust (thrust_body z, ≤ 0)."""
    z0, z1, z2 = -thrust[0], -thrust[1], -thrust[2]
    if z0 * z0 + z1 * z1 + z2 * z2 < FLT_EPSILON:
        z2 = 1.0
    norm = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    z0, z1, z2 = z0 / norm, z1 / norm, z2 / norm
    y0, y1 = -math.sin(yaw), math.cos(yaw)  # the yaw direction turned by π/2
    x0, x1, x2 = y1 * z2, -y0 * z2, y0 * z1 - y1 * z0  # y_C × body_z
    if z2 < 0.0:  # keep the nose to the front while upside down
        x0, x1, x2 = -x0, -x1, -x2
    if abs(z2) < 0.000001:
        x0, x1, x2 = 0.0, 0.0, 1.0
    norm = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / norm, x1 / norm, x2 / norm
    b0, b1, b2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0  # body_z × body_x
    # the rotation's columns are body x, y, z; its quaternion as matrix::Quaternion(Dcm) computes it
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = x0, b0, z0, x1, b1, z1, x2, b2, z2
    trace = r00 + r11 + r22
    if trace > 0.0:
        t = math.sqrt(1.0 + trace)
        q_out[0] = 0.5 * t
        t = 0.5 / t
        q_out[1], q_out[2], q_out[3] = (r21 - r12) * t, (r02 - r20) * t, (r10 - r01) * t
    elif r00 > r11 and r00 > r22:
        t = math.sqrt(1.0 + r00 - r11 - r22)
        q_out[1] = 0.5 * t
        t = 0.5 / t
        q_out[0], q_out[2], q_out[3] = (r21 - r12) * t, (r10 + r01) * t, (r02 + r20) * t
    elif r11 > r22:
        t = math.sqrt(1.0 - r00 + r11 - r22)
        q_out[2] = 0.5 * t
        t = 0.5 / t
        q_out[0], q_out[1], q_out[3] = (r02 - r20) * t, (r10 + r01) * t, (r21 + r12) * t
    else:
        t = math.sqrt(1.0 - r00 - r11 + r22)
        q_out[3] = 0.5 * t
        t = 0.5 / t
        q_out[0], q_out[1], q_out[2] = (r10 - r01) * t, (r02 + r20) * t, (r21 + r12) * t
    return -math.sqrt(thrust[0] ** 2 + thrust[1] ** 2 + thrust[2] ** 2)
