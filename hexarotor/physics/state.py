"""Reading the vehicle state from MuJoCo (world position and velocity, ZYX Euler angles, body rates), and writing
its initial state.

MuJoCo free joint: qpos = [x, y, z, qw, qx, qy, qz], qvel = [world linear velocity, body angular velocity].
"""

import math

import numpy as np
from numba import njit

#: |cos θ| below this is reported as passing the Euler singularity (θ within 1.15° of ±90°, where T(η) amplifies
#: by 1/|cos θ| > 50): wide enough that a flip at 720°/s shows it at 1 kHz.
SINGULARITY_COS_THETA = 0.02


@njit(cache=True)
def euler_from_quaternion(quat: np.ndarray, out: np.ndarray) -> None:
    """ZYX Euler angles (φ, θ, ψ) of a unit quaternion (w, x, y, z), θ in [−π/2, π/2]."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    out[0] = math.atan2(r21, r22)
    out[1] = math.asin(min(1.0, max(-1.0, -r20)))
    out[2] = math.atan2(r10, r00)


def quaternion_from_euler(eta: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) (w, x, y, z) of R = Rz(ψ) Ry(θ) Rx(φ): η (3,) → (4,), or (n, 3) → (n, 4). The one
    Euler → quaternion conversion of the project (initial states, recordings, tests)."""
    half = np.asarray(eta, dtype=np.float64) / 2.0
    cphi, sphi = np.cos(half[..., 0]), np.sin(half[..., 0])
    ctheta, stheta = np.cos(half[..., 1]), np.sin(half[..., 1])
    cpsi, spsi = np.cos(half[..., 2]), np.sin(half[..., 2])
    return np.stack([
        cpsi * ctheta * cphi + spsi * stheta * sphi,
        cpsi * ctheta * sphi - spsi * stheta * cphi,
        cpsi * stheta * cphi + spsi * ctheta * sphi,
        spsi * ctheta * cphi - cpsi * stheta * sphi,
    ], axis=-1)


def write_initial_state(qpos: np.ndarray, qvel: np.ndarray, position: np.ndarray, attitude: np.ndarray,
                        velocity: np.ndarray, angular_velocity: np.ndarray) -> None:
    """One vehicle's pose (world, m; ZYX Euler, rad) and velocities (world m/s, body rad/s) at its start, into
    its MuJoCo qpos and qvel. The motors start at hover thrust in the rotor stage's row (hexarotor.physics.rotors)."""
    qpos[0:3] = position
    qpos[3:7] = quaternion_from_euler(np.asarray(attitude))
    qvel[0:3] = velocity
    qvel[3:6] = angular_velocity


@njit(cache=True, _nrt=False)
def sense(qpos: np.ndarray, qvel: np.ndarray, true_state: np.ndarray) -> float:
    """The true state (12: position, world velocity, Euler angles, body rates) from MuJoCo's qpos and qvel.
    Returns |cos θ|, or −1 when the state is not finite. (A sensor model then makes the measured state.)"""
    for i in range(3):
        true_state[i] = qpos[i]
        true_state[3 + i] = qvel[i]
        true_state[9 + i] = qvel[3 + i]
    euler_from_quaternion(qpos[3:7], true_state[6:9])
    for i in range(12):
        if not math.isfinite(true_state[i]):
            return -1.0
    return abs(math.cos(true_state[7]))
