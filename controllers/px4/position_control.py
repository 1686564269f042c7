"""PX4's multicopter position controller, release v1.12.3: the part of `src/modules/mc_pos_control/
PositionControl/PositionControl.cpp` (`_accelerationControl` and the thrust limits of `_velocityControl`) and of
`ControlMath.cpp` (`limitTilt`, `thrustToAttitude`, `bodyzToAttitude`) that turns the acceleration setpoint into
the normalised thrust vector and the attitude setpoint. Frames are PX4's: NED world, FRD body.

    body_z = normalise(−a_x, −a_y, g), tilted at most MPC_TILTMAX_AIR from up;
    T = (a_z h / g − h) / body_z,z, at most −MPC_THR_MIN;      (h: the hover thrust)
    thrust = T body_z, then T_z ≥ −MPC_THR_MAX and |thrust_xy| ≤ √(MPC_THR_MAX² − T_z²);

the attitude setpoint's body z axis is −thrust, its x axis the yaw setpoint's direction made orthogonal to it.
Before it, the P position loop and the PID velocity loop (`_positionControl`, `_velocityControl`: v1.12.3's,
without the later horizontal thrust margin MPC_THR_XY_MARG).
"""

import math

import numpy as np
from numba import njit

from .attitude_control import FLT_EPSILON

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
def _acceleration_control(acceleration: np.ndarray, hover_thrust: float, limits: np.ndarray,
                          thrust_out: np.ndarray) -> None:
    """PositionControl::_accelerationControl: the thrust vector, tilt-limited, at least MPC_THR_MIN."""
    z0, z1, z2 = -acceleration[0], -acceleration[1], ONE_G
    norm = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
    thrust_out[0], thrust_out[1], thrust_out[2] = z0 / norm, z1 / norm, z2 / norm
    limit_tilt(thrust_out, limits[L_TILT])
    collective = acceleration[2] * (hover_thrust / ONE_G) - hover_thrust
    collective /= thrust_out[2]
    collective = min(collective, -limits[L_THRUST_MIN])
    for i in range(3):
        thrust_out[i] *= collective


@njit(cache=True, _nrt=False)
def _limit_thrust(thrust: np.ndarray, limits: np.ndarray) -> None:
    """_velocityControl's limits: the vertical thrust at most MPC_THR_MAX, the horizontal what is left."""
    high = limits[L_THRUST_MAX]
    thrust[2] = max(thrust[2], -high)
    room = high * high - thrust[2] * thrust[2]
    horizontal_max = math.sqrt(room) if room > 0.0 else 0.0
    horizontal = math.sqrt(thrust[0] ** 2 + thrust[1] ** 2)
    if horizontal > horizontal_max:
        thrust[0] *= horizontal_max / horizontal
        thrust[1] *= horizontal_max / horizontal


@njit(cache=True, _nrt=False)
def acceleration_to_thrust(acceleration: np.ndarray, hover_thrust: float, limits: np.ndarray,
                           thrust_out: np.ndarray) -> None:
    """PositionControl::_accelerationControl, then the thrust limits of _velocityControl: the normalised thrust
    vector (NED) of an acceleration setpoint (m/s², NED)."""
    _acceleration_control(acceleration, hover_thrust, limits, thrust_out)
    _limit_thrust(thrust_out, limits)


#: The position and velocity gains row: MPC_XY_P, MPC_XY_P, MPC_Z_P; the velocity P, I, D (x, y, z: the XY
#: values twice, then Z); the velocity limits MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP, MPC_Z_VEL_MAX_DN (m/s).
P_POSITION, P_VELOCITY, I_VELOCITY, D_VELOCITY, V_LIMITS = 0, 3, 6, 9, 12
POSITION_GAINS_SIZE = 15


def position_gains(parameters: dict[str, float]) -> np.ndarray:
    """The gains row from PX4's parameters (MulticopterPositionControl::parameters_update, v1.12.3)."""
    row = np.empty(POSITION_GAINS_SIZE)
    row[P_POSITION:P_POSITION + 3] = (parameters["MPC_XY_P"], parameters["MPC_XY_P"], parameters["MPC_Z_P"])
    for at, term in ((P_VELOCITY, "P"), (I_VELOCITY, "I"), (D_VELOCITY, "D")):
        xy, z = parameters[f"MPC_XY_VEL_{term}_ACC"], parameters[f"MPC_Z_VEL_{term}_ACC"]
        row[at:at + 3] = (xy, xy, z)
    row[V_LIMITS:V_LIMITS + 3] = (parameters["MPC_XY_VEL_MAX"], parameters["MPC_Z_VEL_MAX_UP"],
                                  parameters["MPC_Z_VEL_MAX_DN"])
    return row


@njit(cache=True, _nrt=False)
def _constrain_xy(a0: float, a1: float, b0: float, b1: float, maximum: float):
    """ControlMath::constrainXY: a + b with |a + b| ≤ maximum, keeping as much of a (the priority) as fits."""
    s0, s1 = a0 + b0, a1 + b1
    if math.sqrt(s0 * s0 + s1 * s1) <= maximum:
        return s0, s1
    length = math.sqrt(a0 * a0 + a1 * a1)
    if length >= maximum:
        return a0 / length * maximum, a1 / length * maximum
    if math.sqrt((b0 - a0) ** 2 + (b1 - a1) ** 2) < 0.001:
        return a0 / length * maximum, a1 / length * maximum
    if length < 0.001:
        norm = math.sqrt(b0 * b0 + b1 * b1)
        return b0 / norm * maximum, b1 / norm * maximum
    norm = math.sqrt(b0 * b0 + b1 * b1)
    u0, u1 = b0 / norm, b1 / norm
    m = u0 * a0 + u1 * a1
    c = a0 * a0 + a1 * a1 - maximum * maximum
    scale = -m + math.sqrt(m * m - c)
    return a0 + u0 * scale, a1 + u1 * scale


@njit(cache=True, _nrt=False)
def position_velocity_control(position: np.ndarray, velocity: np.ndarray, velocity_derivative: np.ndarray,
                              position_setpoint: np.ndarray, velocity_feed_forward: np.ndarray,
                              acceleration_feed_forward: np.ndarray, gains: np.ndarray, limits: np.ndarray,
                              hover_thrust: float, dt: float, integral: np.ndarray, scratch: np.ndarray,
                              thrust_out: np.ndarray) -> None:
    """PositionControl::_positionControl and _velocityControl (v1.12.3, NED): the thrust vector (normalised) from
    the position, velocity and acceleration setpoints; `integral` (the velocity integrator, m/s²) moves in place,
    with PX4's anti-windup (vertical: stopped at the thrust limits; horizontal: tracking, gain 2/P). `scratch`:
    9 floats."""
    vp, vsp, acceleration = scratch[0:3], scratch[3:6], scratch[6:9]
    for i in range(3):
        vp[i] = (position_setpoint[i] - position[i]) * gains[P_POSITION + i]
        vsp[i] = velocity_feed_forward[i] + vp[i]
    vsp[0], vsp[1] = _constrain_xy(vp[0], vp[1], vsp[0] - vp[0], vsp[1] - vp[1], gains[V_LIMITS])
    vsp[2] = min(max(vsp[2], -gains[V_LIMITS + 1]), gains[V_LIMITS + 2])
    for i in range(3):
        vp[i] = vsp[i] - velocity[i]  # the velocity error, from here on
        acceleration[i] = (acceleration_feed_forward[i] + vp[i] * gains[P_VELOCITY + i] + integral[i]
                           - velocity_derivative[i] * gains[D_VELOCITY + i])
    _acceleration_control(acceleration, hover_thrust, limits, thrust_out)
    if ((thrust_out[2] >= -limits[L_THRUST_MIN] and vp[2] >= 0.0)
            or (thrust_out[2] <= -limits[L_THRUST_MAX] and vp[2] <= 0.0)):
        vp[2] = 0.0
    _limit_thrust(thrust_out, limits)
    arw = 2.0 / gains[P_VELOCITY]
    for i in range(2):
        vp[i] -= arw * (acceleration[i] - thrust_out[i] * (ONE_G / hover_thrust))
    for i in range(3):
        if math.isfinite(vp[i]):
            integral[i] += vp[i] * gains[I_VELOCITY + i] * dt
    integral[2] = min(abs(integral[2]), ONE_G) * (1.0 if integral[2] >= 0.0 else -1.0)


@njit(cache=True, _nrt=False)
def quaternion_of_rotation(r00: float, r01: float, r02: float, r10: float, r11: float, r12: float, r20: float,
                           r21: float, r22: float, q_out: np.ndarray) -> None:
    """The quaternion (w, x, y, z) of a rotation matrix, as matrix::Quaternion(const Dcm &) computes it."""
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
    # the rotation's columns are body x, y, z
    quaternion_of_rotation(x0, b0, z0, x1, b1, z1, x2, b2, z2, q_out)
    return -math.sqrt(thrust[0] ** 2 + thrust[1] ** 2 + thrust[2] ** 2)
