"""ZYX Euler-angle kinematics (η = (φ, θ, ψ), R = Rz(ψ) Ry(θ) Rx(φ) maps body to world).

η̇ = T(η) ω with ω the body angular velocity; W(η) = T(η)⁻¹ so ω = W(η) η̇; Ẇ is dW/dt along (η, η̇).
All functions are numba-compiled. The `*_entries` forms return a matrix as 9 floats (row by row) for kernels, which
keep them in registers (15× faster than 3×3 scratch views, measured); the `*_matrix` forms fill a caller's array.
"""

import math

import numpy as np
from numba import njit, vectorize


@njit(cache=True, inline="always")
def euler_rate_entries(sphi: float, cphi: float, ctheta: float, ttheta: float) -> tuple:
    """T(η) row by row (9 floats) from sin φ, cos φ, cos θ, tan θ: kernels keep the matrices in registers."""
    return (1.0, sphi * ttheta, cphi * ttheta,
            0.0, cphi, -sphi,
            0.0, sphi / ctheta, cphi / ctheta)


@njit(cache=True, inline="always")
def body_rate_entries(sphi: float, cphi: float, stheta: float, ctheta: float) -> tuple:
    """W(η) = T(η)⁻¹ row by row (9 floats) from sin φ, cos φ, sin θ, cos θ."""
    return (1.0, 0.0, -stheta,
            0.0, cphi, sphi * ctheta,
            0.0, -sphi, cphi * ctheta)


@njit(cache=True, inline="always")
def body_rate_derivative_entries(sphi: float, cphi: float, stheta: float, ctheta: float, phi_dot: float,
                                 theta_dot: float) -> tuple:
    """Ẇ(η, η̇) = d/dt W(η(t)) row by row (9 floats); equals −T⁻¹ Ṫ T⁻¹ (the thesis's −T⁻² is an erratum)."""
    return (0.0, 0.0, -ctheta * theta_dot,
            0.0, -sphi * phi_dot, cphi * ctheta * phi_dot - sphi * stheta * theta_dot,
            0.0, -cphi * phi_dot, -sphi * ctheta * phi_dot - cphi * stheta * theta_dot)


@njit(cache=True, inline="always")
def _fill(out: np.ndarray, entries: tuple) -> None:
    for i in range(3):
        for j in range(3):
            out[i, j] = entries[3 * i + j]


@njit(cache=True)
def euler_rate_matrix(eta: np.ndarray, out: np.ndarray) -> None:
    """T(η) (3×3): body rates to Euler-angle rates. Singular at θ = ±90°."""
    _fill(out, euler_rate_entries(math.sin(eta[0]), math.cos(eta[0]), math.cos(eta[1]), math.tan(eta[1])))


@njit(cache=True)
def body_rate_matrix(eta: np.ndarray, out: np.ndarray) -> None:
    """W(η) = T(η)⁻¹ (3×3): Euler-angle rates to body rates."""
    _fill(out, body_rate_entries(math.sin(eta[0]), math.cos(eta[0]), math.sin(eta[1]), math.cos(eta[1])))


@njit(cache=True)
def body_rate_matrix_derivative(eta: np.ndarray, eta_dot: np.ndarray, out: np.ndarray) -> None:
    """Ẇ(η, η̇) = d/dt W(η(t)) (3×3)."""
    _fill(out, body_rate_derivative_entries(math.sin(eta[0]), math.cos(eta[0]), math.sin(eta[1]),
                                            math.cos(eta[1]), eta_dot[0], eta_dot[1]))


@njit(cache=True)
def rotation_entries(phi: float, theta: float, psi: float) -> tuple:
    """R = Rz(ψ) Ry(θ) Rx(φ) (body to world) as 9 row-major entries."""
    sphi, cphi = math.sin(phi), math.cos(phi)
    stheta, ctheta = math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    return (cpsi * ctheta, cpsi * stheta * sphi - spsi * cphi, cpsi * stheta * cphi + spsi * sphi,
            spsi * ctheta, spsi * stheta * sphi + cpsi * cphi, spsi * stheta * cphi - cpsi * sphi,
            -stheta, ctheta * sphi, ctheta * cphi)


@njit(cache=True)
def rotation_from_euler(eta: np.ndarray, out: np.ndarray) -> None:
    """R = Rz(ψ) Ry(θ) Rx(φ) (3×3, body to world)."""
    _fill(out, rotation_entries(eta[0], eta[1], eta[2]))


@vectorize(["float64(float64)"], cache=True)
def wrap_angle(angle: float) -> float:
    """An angle (rad) wrapped to (−π, π]: the one wrapping of the project, for a number in a kernel and for arrays
    (it is a NumPy ufunc) in the metrics and the recording alike."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))
