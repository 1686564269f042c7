"""Backstepping position and attitude controller (docs/equations.md, with the thesis's errata fixed).

Position:  e_x = X_d − X,  u₁ = Ẋ_d + K₁e_x,  e₁ = u₁ − v,
           F_des = Rᵀ(m Ẍ_d + m K₁(Ẋ_d − v) + m g e₃ + e_x + K₂e₁)                      (body frame, N)
Attitude:  e_η = η_d − η (yaw wrapped),  u₂ = W(η)(η̇_d + K₃e_η),  e₂ = u₂ − ω,
           M_des = J u̇₂ + ω × Jω + T(η)ᵀe_η + K₄e₂                                   (body frame, N·m)
Adaptation signal ξ = [Rᵀe₁; e₂]; baseline Lyapunov function
V₀ = ½|e_x|² + (m/2)|e₁|² + ½|e_η|² + ½e₂ᵀJe₂.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .kernel import KernelSpec
from .kinematics import (
    body_rate_derivative_entries,
    body_rate_entries,
    euler_rate_entries,
    wrap_angle,
)
from .position_loop import K3, K4, check_vehicle, position_loop, rigid_body_terms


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


@njit(cache=True, inline="always")
def _virtual_control(sphi: float, cphi: float, stheta: float, ctheta: float, eta_dot: tuple, eta_d_dot: tuple,
                     eta_d_ddot: tuple, attitude_error: tuple, k3: tuple) -> tuple:
    """(u₂, u̇₂) as 6 floats: u₂ = W(η)(η̇_d + K₃e_η), u̇₂ = Ẇ(η̇_d + K₃e_η) + W(η̈_d + K₃(η̇_d − η̇))."""
    w = body_rate_entries(sphi, cphi, stheta, ctheta)
    w_dot = body_rate_derivative_entries(sphi, cphi, stheta, ctheta, eta_dot[0], eta_dot[1])
    a0 = eta_d_dot[0] + k3[0] * attitude_error[0]
    a1 = eta_d_dot[1] + k3[1] * attitude_error[1]
    a2 = eta_d_dot[2] + k3[2] * attitude_error[2]
    b0 = eta_d_ddot[0] + k3[0] * (eta_d_dot[0] - eta_dot[0])
    b1 = eta_d_ddot[1] + k3[1] * (eta_d_dot[1] - eta_dot[1])
    b2 = eta_d_ddot[2] + k3[2] * (eta_d_dot[2] - eta_dot[2])
    return (w[0] * a0 + w[1] * a1 + w[2] * a2,
            w[3] * a0 + w[4] * a1 + w[5] * a2,
            w[6] * a0 + w[7] * a1 + w[8] * a2,
            w_dot[0] * a0 + w_dot[1] * a1 + w_dot[2] * a2 + w[0] * b0 + w[1] * b1 + w[2] * b2,
            w_dot[3] * a0 + w_dot[4] * a1 + w_dot[5] * a2 + w[3] * b0 + w[4] * b1 + w[5] * b2,
            w_dot[6] * a0 + w_dot[7] * a1 + w_dot[8] * a2 + w[6] * b0 + w[7] * b1 + w[8] * b2)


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
    u = _virtual_control(math.sin(eta[0]), math.cos(eta[0]), math.sin(eta[1]), math.cos(eta[1]),
                         (eta_dot[0], eta_dot[1], eta_dot[2]), (eta_d_dot[0], eta_d_dot[1], eta_d_dot[2]),
                         (eta_d_ddot[0], eta_d_ddot[1], eta_d_ddot[2]),
                         (attitude_error[0], attitude_error[1], attitude_error[2]), (k3[0], k3[1], k3[2]))
    for i in range(3):
        u2[i] = u[i]
        u2_dot[i] = u[3 + i]


# The controller's parameter row (BacksteppingController.kernel): m, J (row-major), K₁…K₄, g (the position loop's
# offsets), then the Tᵀe_η flag.
TRANSPOSE_CROSS_TERM = 23
PARAMETERS = 24


@njit(cache=True, _nrt=False)
def backstepping_kernel(
    state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray, wrench_out: np.ndarray,
    adaptation_signal_out: np.ndarray, errors_out: np.ndarray,
) -> float:
    """One control step: state (12), R body→world, reference (33), parameter row p → W_des (body frame), ξ, the
    errors (layouts: controllers.state_layout); returns V₀. Gravity g (m/s²) acts along −z of the world. Reads p by
    index and keeps its temporaries in registers (array views cost ≈ 20 ns each here: more than the arithmetic).
    p[TRANSPOSE_CROSS_TERM] = 0 reproduces the thesis's erratum (T e_η instead of Tᵀe_η)."""
    v0 = position_loop(state, rotation, reference, p, wrench_out, adaptation_signal_out, errors_out)

    # Attitude loop.
    sphi, cphi = math.sin(state[6]), math.cos(state[6])
    stheta, ctheta = math.sin(state[7]), math.cos(state[7])
    t = euler_rate_entries(sphi, cphi, ctheta, math.tan(state[7]))
    omega = (state[9], state[10], state[11])
    eta_dot = (t[0] * omega[0] + t[1] * omega[1] + t[2] * omega[2],
               t[3] * omega[0] + t[4] * omega[1] + t[5] * omega[2],
               t[6] * omega[0] + t[7] * omega[1] + t[8] * omega[2])
    e_eta = (reference[9] - state[6], reference[10] - state[7], wrap_angle(reference[11] - state[8]))
    u = _virtual_control(sphi, cphi, stheta, ctheta, eta_dot, (reference[12], reference[13], reference[14]),
                         (reference[15], reference[16], reference[17]), e_eta, (p[K3], p[K3 + 1], p[K3 + 2]))
    j, gyroscopic = rigid_body_terms(p, omega)
    transpose = p[TRANSPOSE_CROSS_TERM] > 0.5
    for i in range(3):
        e_2 = u[i] - omega[i]
        errors_out[6 + i] = e_eta[i]
        errors_out[9 + i] = e_2
        adaptation_signal_out[3 + i] = e_2
        if transpose:
            cross = t[i] * e_eta[0] + t[3 + i] * e_eta[1] + t[6 + i] * e_eta[2]
        else:
            cross = t[3 * i] * e_eta[0] + t[3 * i + 1] * e_eta[1] + t[3 * i + 2] * e_eta[2]
        wrench_out[3 + i] = (
            j[3 * i] * u[3] + j[3 * i + 1] * u[4] + j[3 * i + 2] * u[5]
            + gyroscopic[i] + cross + p[K4 + i] * e_2
        )

    # Baseline Lyapunov function V₀ = V_x + ½|e_η|² + ½e₂ᵀJe₂.
    for i in range(3):
        e_2j = j[3 * i] * errors_out[9] + j[3 * i + 1] * errors_out[10] + j[3 * i + 2] * errors_out[11]
        v0 += 0.5 * errors_out[6 + i] ** 2 + 0.5 * errors_out[9 + i] * e_2j
    return v0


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
        check_vehicle(mass, gravity)
        self.mass = float(mass)
        self.gravity = float(gravity)
        self.inertia = np.ascontiguousarray(inertia, dtype=np.float64).reshape(3, 3)
        self.gains = gains
        self.thesis_cross_term = thesis_cross_term
        self._k1 = _as_gain("k1", gains.k1)
        self._k2 = _as_gain("k2", gains.k2)
        self._k3 = _as_gain("k3", gains.k3)
        self._k4 = _as_gain("k4", gains.k4)
        self._parameters = self.parameters()

    def parameters(self) -> np.ndarray:
        """The parameter row `backstepping_kernel` reads (offsets MASS … TRANSPOSE_CROSS_TERM)."""
        return np.concatenate([[self.mass], self.inertia.ravel(), self._k1, self._k2, self._k3, self._k4,
                               [self.gravity, 0.0 if self.thesis_cross_term else 1.0]])

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and this controller's parameter row."""
        return KernelSpec(backstepping_kernel, self.parameters())

    def compute(
        self,
        state: np.ndarray,
        rotation: np.ndarray,
        reference: np.ndarray,
        wrench_out: np.ndarray,
        adaptation_signal_out: np.ndarray,
        errors_out: np.ndarray,
    ) -> float:
        """state (12), rotation R body→world (3×3), reference (33) → W_des (6), ξ (6), errors (12); returns V₀."""
        return backstepping_kernel(state, rotation, reference, self._parameters, wrench_out,
                                   adaptation_signal_out, errors_out)
