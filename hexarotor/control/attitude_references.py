"""Attitude references: each writes both forms of the desired attitude at time t (s), 24 numbers:

    out[0:9]   ZYX Euler angles η_d, η̇_d, η̈_d (rad, rad/s, rad/s²), for controllers on Euler angles;
    out[9:18]  R_d, body to world, row-major;  out[18:21] Ω_d;  out[21:24] Ω̇_d (body frame, rad/s, rad/s²).

`EulerAttitude` wraps a 9-number Euler reference (`hexarotor.control.references`) and derives the rotation form,
which is defined for every η. `AxisRotation` (and `constant_rotation`) are given as rotations, which Euler angles
cannot always follow (a flip passes θ = ±90°); their Euler form is derived and is singular there.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from hexarotor.control.references import Sinusoid, sinusoid_kernel
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.controllers.kinematics import euler_form_of_rotation, rotation_entries, rotation_form_of_euler

#: Numbers an attitude reference writes per instant.
ATTITUDE_REFERENCE_SIZE = 24


@njit(cache=True, _nrt=False)
def euler_attitude_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """The attitude stage kernel of `EulerAttitude` (p: a `Sinusoid`'s row): the Euler form, then the rotation."""
    sinusoid_kernel(t, p, out[0:9])
    rotation_form_of_euler(out)


@dataclass(frozen=True)
class EulerAttitude:
    """An attitude given as ZYX Euler angles (rad) by a sinusoid per angle (a constant one included)."""

    angles: Sinusoid

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write both forms (24) at t (s)."""
        euler_attitude_kernel(t, self.kernel().parameters, out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        return KernelSpec(euler_attitude_kernel, self.angles.kernel().parameters)


def rotation_from_quaternion(quaternion: tuple[float, float, float, float]) -> np.ndarray:
    """R (3×3, body to world) of a quaternion (w, x, y, z), normalised here; ValueError for a zero one."""
    q = np.asarray(quaternion, dtype=np.float64)
    scale = float(np.max(np.abs(q))) if q.size else 0.0
    if not (math.isfinite(scale) and scale > 0.0) or float(np.linalg.norm(q / scale)) * scale <= 1e-9:
        raise ValueError(f"a quaternion must be finite and non-zero, got {tuple(quaternion)!r}")
    q = q / scale
    w, x, y, z = q / float(np.linalg.norm(q))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotation_from_euler_angles(eta: tuple[float, float, float]) -> np.ndarray:
    """R = Rz(ψ) Ry(θ) Rx(φ) (3×3) of η (rad)."""
    return np.array(rotation_entries(float(eta[0]), float(eta[1]), float(eta[2]))).reshape(3, 3)


@njit(cache=True, _nrt=False)
def axis_rotation_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """The attitude stage kernel of `AxisRotation`: p = [R₀ (9, row-major), axis a (3, unit), angle Φ (rad),
    start t₀ (s), duration T (s)]. R_d = R₀ Rot(a, φ(t)), Ω_d = φ̇ a, Ω̇_d = φ̈ a, with φ(s) = Φ (s − sin(2πs)/2π),
    s = (t − t₀)/T clipped to [0, 1]: the rate rises from 0 and returns to 0 (1 − cos profile, mean rate Φ/T)."""
    duration = p[14]
    s = (t - p[13]) / duration
    angle, rate, acceleration = 0.0, 0.0, 0.0
    if s >= 1.0:
        angle = p[12]
    elif s > 0.0:
        two_pi_s = 2.0 * math.pi * s
        angle = p[12] * (s - math.sin(two_pi_s) / (2.0 * math.pi))
        rate = p[12] / duration * (1.0 - math.cos(two_pi_s))
        acceleration = p[12] / (duration * duration) * 2.0 * math.pi * math.sin(two_pi_s)
    ax, ay, az = p[9], p[10], p[11]
    c, sn = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    turn = (c + ax * ax * k, ax * ay * k - az * sn, ax * az * k + ay * sn,
            ay * ax * k + az * sn, c + ay * ay * k, ay * az * k - ax * sn,
            az * ax * k - ay * sn, az * ay * k + ax * sn, c + az * az * k)  # Rodrigues: Rot(a, φ)
    for i in range(3):
        for j in range(3):
            out[9 + 3 * i + j] = p[3 * i] * turn[j] + p[3 * i + 1] * turn[3 + j] + p[3 * i + 2] * turn[6 + j]
    for i in range(3):
        out[18 + i] = rate * p[9 + i]
        out[21 + i] = acceleration * p[9 + i]
    euler_form_of_rotation(out)


@dataclass(frozen=True)
class AxisRotation:
    """From attitude `initial` (3×3 R₀, body to world), turn by `angle` (rad) about the body axis `axis` (fixed in
    the body, normalised here) between `start` and `start + duration` (s), then hold. angle = 0 holds R₀."""

    initial: np.ndarray
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    angle: float = 0.0
    start: float = 0.0
    duration: float = 1.0
    _parameters: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        initial = np.asarray(self.initial, dtype=np.float64).reshape(3, 3)
        if not np.allclose(initial.T @ initial, np.eye(3), atol=1e-9) or np.linalg.det(initial) < 0.0:
            raise ValueError("the initial attitude must be a rotation matrix")
        axis = np.asarray(self.axis, dtype=np.float64)
        norm = float(np.linalg.norm(axis))
        if not (math.isfinite(norm) and norm > 1e-9):
            raise ValueError(f"the axis must be finite and non-zero, got {tuple(self.axis)!r}")
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        parameters = np.concatenate([initial.ravel(), axis / norm, [self.angle, self.start, self.duration]])
        object.__setattr__(self, "_parameters", parameters)

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write both forms (24) at t (s)."""
        axis_rotation_kernel(t, self._parameters, out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        return KernelSpec(axis_rotation_kernel, self._parameters.copy())


def constant_rotation(rotation: np.ndarray) -> AxisRotation:
    """Hold the attitude R (3×3, body to world)."""
    return AxisRotation(np.asarray(rotation, dtype=np.float64))
