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


@njit(cache=True, _nrt=False)
def rotation_from_euler(eta: np.ndarray, out: np.ndarray) -> None:
    """R = Rz(ψ) Ry(θ) Rx(φ) (3×3, body to world)."""
    _fill(out, rotation_entries(eta[0], eta[1], eta[2]))


@vectorize(["float64(float64)"], cache=True)
def wrap_angle(angle: float) -> float:
    """An angle (rad) wrapped to (−π, π]: the one wrapping of the project, for a number in a kernel and for arrays
    (it is a NumPy ufunc) in the metrics and the recording alike."""
    return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))


#: |cos θ| is held at least this far from zero when a rotation is turned into Euler-angle rates (θ = ±90°).
EULER_RATE_COS_FLOOR = 1e-9


@njit(cache=True)
def euler_from_rotation(r: np.ndarray, out: np.ndarray) -> None:
    """ZYX Euler angles (φ, θ, ψ), θ in [−π/2, π/2], of R (9 entries, row-major, body to world)."""
    out[0] = math.atan2(r[7], r[8])
    out[1] = math.asin(min(1.0, max(-1.0, -r[6])))
    out[2] = math.atan2(r[3], r[0])


@njit(cache=True)
def rotation_form_of_euler(out: np.ndarray) -> None:
    """An attitude reference's rotation form from its Euler form: out[0:9] = (η, η̇, η̈) → out[9:18] = R(η)
    (row-major), out[18:21] = Ω = W(η) η̇, out[21:24] = Ω̇ = Ẇ η̇ + W η̈ (body frame). Defined for every η."""
    sphi, cphi = math.sin(out[0]), math.cos(out[0])
    stheta, ctheta = math.sin(out[1]), math.cos(out[1])
    r = rotation_entries(out[0], out[1], out[2])
    w = body_rate_entries(sphi, cphi, stheta, ctheta)
    w_dot = body_rate_derivative_entries(sphi, cphi, stheta, ctheta, out[3], out[4])
    for i in range(9):
        out[9 + i] = r[i]
    for i in range(3):
        rate = 0.0
        acceleration = 0.0
        for j in range(3):
            rate += w[3 * i + j] * out[3 + j]
            acceleration += w_dot[3 * i + j] * out[3 + j] + w[3 * i + j] * out[6 + j]
        out[18 + i] = rate
        out[21 + i] = acceleration


@njit(cache=True)
def euler_form_of_rotation(out: np.ndarray) -> None:
    """An attitude reference's Euler form from its rotation form: out[9:24] = (R, Ω, Ω̇) → out[0:9] = (η, η̇, η̈)
    with η̇ = T(η) Ω and η̈ = T(η)(Ω̇ − Ẇ η̇). Singular at θ = ±90°, where |cos θ| is held at
    EULER_RATE_COS_FLOOR: the rates are then huge but finite (a controller on Euler angles cannot follow there)."""
    euler_from_rotation(out[9:18], out[0:3])
    sphi, cphi = math.sin(out[0]), math.cos(out[0])
    stheta, ctheta = math.sin(out[1]), math.cos(out[1])
    if abs(ctheta) < EULER_RATE_COS_FLOOR:
        ctheta = EULER_RATE_COS_FLOOR
    t = euler_rate_entries(sphi, cphi, ctheta, stheta / ctheta)
    for i in range(3):
        out[3 + i] = t[3 * i] * out[18] + t[3 * i + 1] * out[19] + t[3 * i + 2] * out[20]
    w_dot = body_rate_derivative_entries(sphi, cphi, stheta, ctheta, out[3], out[4])
    residual = (out[21] - (w_dot[0] * out[3] + w_dot[1] * out[4] + w_dot[2] * out[5]),
                out[22] - (w_dot[3] * out[3] + w_dot[4] * out[4] + w_dot[5] * out[5]),
                out[23] - (w_dot[6] * out[3] + w_dot[7] * out[4] + w_dot[8] * out[5]))
    for i in range(3):
        out[6 + i] = t[3 * i] * residual[0] + t[3 * i + 1] * residual[1] + t[3 * i + 2] * residual[2]
