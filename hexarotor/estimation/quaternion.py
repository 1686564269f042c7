"""Unit quaternions (w, x, y, z; Hamilton, body to world) for the estimator and the onboard sensors, as kernels
that allocate nothing: products, the exponential of a rotation vector, rotation matrices and Euler angles (ZYX, as
the rest of the testbed)."""

import math

import numpy as np
from numba import njit


@njit(cache=True, _nrt=False)
def quaternion_product(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a ⊗ b (out may not be a or b)."""
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]


@njit(cache=True, _nrt=False)
def rotate_by_vector(q: np.ndarray, x: float, y: float, z: float, scratch: np.ndarray) -> None:
    """q ← q ⊗ Exp(θ) for the rotation vector θ = (x, y, z) (rad, in q's own frame: a body-frame rotation), then
    normalised. `scratch`: 8 floats."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        c, s = 1.0, 0.5  # sin(a/2)/a → 1/2
    else:
        c, s = math.cos(0.5 * angle), math.sin(0.5 * angle) / angle
    delta = scratch[0:4]
    delta[0], delta[1], delta[2], delta[3] = c, s * x, s * y, s * z
    product = scratch[4:8]
    quaternion_product(q, delta, product)
    norm = math.sqrt(product[0] ** 2 + product[1] ** 2 + product[2] ** 2 + product[3] ** 2)
    for i in range(4):
        q[i] = product[i] / norm


@njit(cache=True, _nrt=False)
def rotation_vector_between(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """The rotation vector θ (rad, in a's frame) with b = a ⊗ Exp(θ): Log(a* ⊗ b), the shorter way round."""
    w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    x = a[0] * b[1] - a[1] * b[0] - a[2] * b[3] + a[3] * b[2]
    y = a[0] * b[2] + a[1] * b[3] - a[2] * b[0] - a[3] * b[1]
    z = a[0] * b[3] - a[1] * b[2] + a[2] * b[1] - a[3] * b[0]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    factor = 2.0 if s < 1e-12 else 2.0 * math.atan2(s, w) / s
    out[0], out[1], out[2] = factor * x, factor * y, factor * z


@njit(cache=True, _nrt=False)
def rotation_of_quaternion(q: np.ndarray, out: np.ndarray) -> None:
    """R (9, row-major, body to world) of the unit quaternion q."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = 1.0 - 2.0 * (y * y + z * z)
    out[1] = 2.0 * (x * y - w * z)
    out[2] = 2.0 * (x * z + w * y)
    out[3] = 2.0 * (x * y + w * z)
    out[4] = 1.0 - 2.0 * (x * x + z * z)
    out[5] = 2.0 * (y * z - w * x)
    out[6] = 2.0 * (x * z - w * y)
    out[7] = 2.0 * (y * z + w * x)
    out[8] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, _nrt=False)
def quaternion_of_euler(phi: float, theta: float, psi: float, out: np.ndarray) -> None:
    """The unit quaternion of R = Rz(ψ) Ry(θ) Rx(φ) (rad)."""
    cphi, sphi = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ctheta, stheta = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cpsi, spsi = math.cos(0.5 * psi), math.sin(0.5 * psi)
    out[0] = cpsi * ctheta * cphi + spsi * stheta * sphi
    out[1] = cpsi * ctheta * sphi - spsi * stheta * cphi
    out[2] = cpsi * stheta * cphi + spsi * ctheta * sphi
    out[3] = spsi * ctheta * cphi - cpsi * stheta * sphi
