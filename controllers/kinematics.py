"""ZYX Euler-angle kinematics (η = (φ, θ, ψ), R = Rz(ψ) Ry(θ) Rx(φ) maps body to world).

η̇ = T(η) ω with ω the body angular velocity; W(η) = T(η)⁻¹ so ω = W(η) η̇; Ẇ is dW/dt along (η, η̇).
All functions are numba-compiled and write into caller-owned arrays, so a control step allocates nothing.
"""

import math

import numpy as np
from numba import njit, vectorize


@njit(cache=True)
def euler_rate_matrix(eta: np.ndarray, out: np.ndarray) -> None:
    """T(η) (3×3): body rates to Euler-angle rates. Singular at θ = ±90°."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    ctheta, ttheta = math.cos(eta[1]), math.tan(eta[1])
    out[0, 0], out[0, 1], out[0, 2] = 1.0, sphi * ttheta, cphi * ttheta
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cphi, -sphi
    out[2, 0], out[2, 1], out[2, 2] = 0.0, sphi / ctheta, cphi / ctheta


@njit(cache=True)
def body_rate_matrix(eta: np.ndarray, out: np.ndarray) -> None:
    """W(η) = T(η)⁻¹ (3×3): Euler-angle rates to body rates."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    stheta, ctheta = math.sin(eta[1]), math.cos(eta[1])
    out[0, 0], out[0, 1], out[0, 2] = 1.0, 0.0, -stheta
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cphi, sphi * ctheta
    out[2, 0], out[2, 1], out[2, 2] = 0.0, -sphi, cphi * ctheta


@njit(cache=True)
def body_rate_matrix_derivative(eta: np.ndarray, eta_dot: np.ndarray, out: np.ndarray) -> None:
    """Ẇ(η, η̇) = d/dt W(η(t)) (3×3); equals −T⁻¹ Ṫ T⁻¹ (the thesis's −T⁻² is an erratum)."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    stheta, ctheta = math.sin(eta[1]), math.cos(eta[1])
    phi_dot, theta_dot = eta_dot[0], eta_dot[1]
    out[0, 0], out[0, 1], out[0, 2] = 0.0, 0.0, -ctheta * theta_dot
    out[1, 0], out[1, 1] = 0.0, -sphi * phi_dot
    out[1, 2] = cphi * ctheta * phi_dot - sphi * stheta * theta_dot
    out[2, 0], out[2, 1] = 0.0, -cphi * phi_dot
    out[2, 2] = -sphi * ctheta * phi_dot - cphi * stheta * theta_dot


@njit(cache=True)
def rotation_from_euler(eta: np.ndarray, out: np.ndarray) -> None:
    """R = Rz(ψ) Ry(θ) Rx(φ) (3×3, body to world)."""
    sphi, cphi = math.sin(eta[0]), math.cos(eta[0])
    stheta, ctheta = math.sin(eta[1]), math.cos(eta[1])
    spsi, cpsi = math.sin(eta[2]), math.cos(eta[2])
    out[0, 0] = cpsi * ctheta
    out[0, 1] = cpsi * stheta * sphi - spsi * cphi
    out[0, 2] = cpsi * stheta * cphi + spsi * sphi
    out[1, 0] = spsi * ctheta
    out[1, 1] = spsi * stheta * sphi + cpsi * cphi
    out[1, 2] = spsi * stheta * cphi - cpsi * sphi
    out[2, 0] = -stheta
    out[2, 1] = ctheta * sphi
    out[2, 2] = ctheta * cphi


@vectorize(["float64(float64)"], cache=True)
def wrap_angle(angle: float) -> float:
    """An angle (rad) wrapped to (−π, π]: the one wrapping of the project, for a number in a kernel and for arrays
    (it is a NumPy ufunc) in the metrics and the recording alike."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))
