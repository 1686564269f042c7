"""Backstepping position and attitude controller (docs/equations.md, with the thesis's errata fixed).

Position:  e_x = X_d − X,  u₁ = Ẋ_d + K₁e_x,  e₁ = u₁ − v,
           F_des = Rᵀ(m Ẍ_d + m K₁(Ẋ_d − v) + m g e₃ + e_x + K₂e₁)                      (body frame, N)
Attitude:  e_η = η_d − η (yaw wrapped),  u₂ = W(η)(η̇_d + K₃e_η),  e₂ = u₂ − ω,
           M_des = J u̇₂ + ω × Jω + T(η)ᵀe_η + K₄e₂                                   (body frame, N·m)
Adaptation signal ξ = [Rᵀe₁; e₂]; baseline Lyapunov function
V₀ = ½|e_x|² + (m/2)|e₁|² + ½|e_η|² + ½e₂ᵀJe₂.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from .kernel import KernelSpec
from .kinematics import (
    body_rate_matrix,
    body_rate_matrix_derivative,
    euler_rate_matrix,
    wrap_angle,
)


def _as_gain(name: str, value: float | tuple[float, float, float]) -> np.ndarray:
    gain = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(gain)) or np.any(gain <= 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return gain


@dataclass(frozen=True)
class BacksteppingGains:
    """Diagonal gains K₁…K₄ (a scalar or three per-axis values each). Defaults from docs/equations.md."""

    k1: float | tuple[float, float, float] = 2.0
    k2: float | tuple[float, float, float] = 8.0
    k3: float | tuple[float, float, float] = 6.0
    k4: float | tuple[float, float, float] = 0.6


@njit(cache=True)
def attitude_virtual_control(
    eta: np.ndarray,
    eta_dot: np.ndarray,
    eta_d: np.ndarray,
    eta_d_dot: np.ndarray,
    eta_d_ddot: np.ndarray,
    attitude_error: np.ndarray,
    k3: np.ndarray,
    u2: np.ndarray,
    u2_dot: np.ndarray,
) -> None:
    """u₂ = W(η)(η̇_d + K₃e_η) and u̇₂ = Ẇ(η̇_d + K₃e_η) + W(η̈_d + K₃(η̇_d − η̇)); e_η given (yaw wrapped)."""
    _attitude_virtual_control(eta, eta_dot, eta_d, eta_d_dot, eta_d_ddot, attitude_error, k3, u2, u2_dot,
                              np.empty(SCRATCH))


#: Floats of scratch `backstepping_wrench` uses (30 of its own, then 24 for the attitude virtual control).
SCRATCH = 54


@njit(cache=True)
def _attitude_virtual_control(
    eta: np.ndarray, eta_dot: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray, eta_d_ddot: np.ndarray,
    attitude_error: np.ndarray, k3: np.ndarray, u2: np.ndarray, u2_dot: np.ndarray, scratch: np.ndarray,
) -> None:
    """`attitude_virtual_control` with its temporaries in `scratch` (24 floats): no allocation per step."""
    w = scratch[0:9].reshape((3, 3))
    w_dot = scratch[9:18].reshape((3, 3))
    body_rate_matrix(eta, w)
    body_rate_matrix_derivative(eta, eta_dot, w_dot)
    a = scratch[18:21]
    b = scratch[21:24]
    for i in range(3):
        a[i] = eta_d_dot[i] + k3[i] * attitude_error[i]
        b[i] = eta_d_ddot[i] + k3[i] * (eta_d_dot[i] - eta_dot[i])
    for i in range(3):
        u2[i] = w[i, 0] * a[0] + w[i, 1] * a[1] + w[i, 2] * a[2]
        u2_dot[i] = (
            w_dot[i, 0] * a[0] + w_dot[i, 1] * a[1] + w_dot[i, 2] * a[2]
            + w[i, 0] * b[0] + w[i, 1] * b[1] + w[i, 2] * b[2]
        )


@njit(cache=True)
def backstepping_wrench(
    state: np.ndarray,
    rotation: np.ndarray,
    reference: np.ndarray,
    k1: np.ndarray,
    k2: np.ndarray,
    k3: np.ndarray,
    k4: np.ndarray,
    mass: float,
    inertia: np.ndarray,
    gravity: float,
    transpose_cross_term: bool,
    wrench_out: np.ndarray,
    adaptation_signal_out: np.ndarray,
    errors_out: np.ndarray,
    scratch: np.ndarray,
) -> float:
    """One control step (gravity: g in m/s², along −z of the world). Layouts: controllers.state_layout. Returns V₀.
    `scratch` (SCRATCH floats) holds the temporaries, so a step allocates nothing.

    transpose_cross_term=False reproduces the thesis's erratum (T e_η instead of Tᵀe_η).
    """
    # Position loop.
    f_world = scratch[0:3]
    for i in range(3):
        e_x = reference[i] - state[i]
        e_x_dot = reference[3 + i] - state[3 + i]
        e_1 = reference[3 + i] + k1[i] * e_x - state[3 + i]
        errors_out[i] = e_x
        errors_out[3 + i] = e_1
        f_world[i] = mass * reference[6 + i] + mass * k1[i] * e_x_dot + e_x + k2[i] * e_1
    f_world[2] += mass * gravity
    for i in range(3):
        wrench_out[i] = rotation[0, i] * f_world[0] + rotation[1, i] * f_world[1] + rotation[2, i] * f_world[2]
        adaptation_signal_out[i] = (
            rotation[0, i] * errors_out[3] + rotation[1, i] * errors_out[4] + rotation[2, i] * errors_out[5]
        )

    # Attitude loop.
    eta = state[6:9]
    omega = state[9:12]
    t = scratch[3:12].reshape((3, 3))
    euler_rate_matrix(eta, t)
    eta_dot = scratch[12:15]
    e_eta = scratch[15:18]
    for i in range(3):
        eta_dot[i] = t[i, 0] * omega[0] + t[i, 1] * omega[1] + t[i, 2] * omega[2]
        e_eta[i] = reference[9 + i] - eta[i]
    e_eta[2] = wrap_angle(e_eta[2])
    u2 = scratch[18:21]
    u2_dot = scratch[21:24]
    _attitude_virtual_control(
        eta, eta_dot, reference[9:12], reference[12:15], reference[15:18], e_eta, k3, u2, u2_dot, scratch[30:54]
    )
    j_omega = scratch[24:27]
    for i in range(3):
        j_omega[i] = inertia[i, 0] * omega[0] + inertia[i, 1] * omega[1] + inertia[i, 2] * omega[2]
    gyroscopic = scratch[27:30]
    gyroscopic[0] = omega[1] * j_omega[2] - omega[2] * j_omega[1]
    gyroscopic[1] = omega[2] * j_omega[0] - omega[0] * j_omega[2]
    gyroscopic[2] = omega[0] * j_omega[1] - omega[1] * j_omega[0]
    for i in range(3):
        e_2 = u2[i] - omega[i]
        errors_out[6 + i] = e_eta[i]
        errors_out[9 + i] = e_2
        adaptation_signal_out[3 + i] = e_2
        if transpose_cross_term:
            cross = t[0, i] * e_eta[0] + t[1, i] * e_eta[1] + t[2, i] * e_eta[2]
        else:
            cross = t[i, 0] * e_eta[0] + t[i, 1] * e_eta[1] + t[i, 2] * e_eta[2]
        wrench_out[3 + i] = (
            inertia[i, 0] * u2_dot[0] + inertia[i, 1] * u2_dot[1] + inertia[i, 2] * u2_dot[2]
            + gyroscopic[i] + cross + k4[i] * e_2
        )

    # Baseline Lyapunov function V₀.
    v0 = 0.0
    for i in range(3):
        e_2j = 0.0
        for j in range(3):
            e_2j += inertia[i, j] * errors_out[9 + j]
        v0 += 0.5 * errors_out[i] ** 2 + 0.5 * mass * errors_out[3 + i] ** 2
        v0 += 0.5 * errors_out[6 + i] ** 2 + 0.5 * errors_out[9 + i] * e_2j
    return v0


@njit(cache=True)
def backstepping_kernel(
    measured: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray, wrench_out: np.ndarray,
    adaptation_signal_out: np.ndarray, errors_out: np.ndarray,
) -> float:
    """The controller stage kernel. p = [m, J (9, row-major), K₁, K₂, K₃, K₄ (3 each), g, 1 if Tᵀe_η else 0,
    scratch (SCRATCH)]."""
    return backstepping_wrench(
        measured, rotation, reference, p[10:13], p[13:16], p[16:19], p[19:22], p[0], p[1:10].reshape((3, 3)),
        p[22], p[23] > 0.5, wrench_out, adaptation_signal_out, errors_out, p[24:24 + SCRATCH],
    )


class BacksteppingController:
    """Backstepping position + attitude controller for a fully actuated vehicle of mass m (kg), inertia J (kg·m²),
    under gravity g (m/s², the model's: 9.81 by default).

    `compute` writes W_des (body frame), ξ and the errors into caller arrays and returns V₀.
    """

    name = "backstepping"
    #: The tracking errors `compute` writes, in order (name, width): e_x, e₁ = u₁ − v, e_η, e₂ = u₂ − ω.
    error_fields = (("position_error", 3), ("velocity_error", 3), ("attitude_error", 3),
                    ("angular_velocity_error", 3))

    def __init__(
        self,
        mass: float,
        inertia: np.ndarray,
        gains: BacksteppingGains = BacksteppingGains(),
        thesis_cross_term: bool = False,
        gravity: float = 9.81,
    ) -> None:
        if not (np.isfinite(mass) and mass > 0.0):
            raise ValueError(f"mass must be positive, got {mass!r}")
        self.mass = float(mass)
        if not (np.isfinite(gravity) and gravity >= 0.0):
            raise ValueError(f"gravity must be a non-negative number (m/s²), got {gravity!r}")
        self.gravity = float(gravity)
        self.inertia = np.ascontiguousarray(inertia, dtype=np.float64).reshape(3, 3)
        self.gains = gains
        self.thesis_cross_term = thesis_cross_term
        self._k1 = _as_gain("k1", gains.k1)
        self._k2 = _as_gain("k2", gains.k2)
        self._k3 = _as_gain("k3", gains.k3)
        self._k4 = _as_gain("k4", gains.k4)
        self._scratch = np.zeros(SCRATCH)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and this controller's parameter row."""
        parameters = np.concatenate([[self.mass], self.inertia.ravel(), self._k1, self._k2, self._k3, self._k4,
                                     [self.gravity, 0.0 if self.thesis_cross_term else 1.0], np.zeros(SCRATCH)])
        return KernelSpec(backstepping_kernel, parameters)

    def compute(
        self,
        state: np.ndarray,
        rotation: np.ndarray,
        reference: np.ndarray,
        wrench_out: np.ndarray,
        adaptation_signal_out: np.ndarray,
        errors_out: np.ndarray,
    ) -> float:
        """state (12), rotation R body→world (3×3), reference (18) → W_des (6), ξ (6), errors (12); returns V₀."""
        return backstepping_wrench(
            state, rotation, reference, self._k1, self._k2, self._k3, self._k4, self.mass, self.inertia,
            self.gravity, not self.thesis_cross_term, wrench_out, adaptation_signal_out, errors_out, self._scratch,
        )
