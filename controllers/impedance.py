"""Spatial impedance (PD) controller on SE(3): the thesis's first attempt (its Appendix A.1), whose Lyapunov
derivative is only negative semi-definite (docs/equations.md, "The impedance controller").

    e_x = X_d − X,  e_v = Ẋ_d − v,  F_des = Rᵀ(K_p e_x + K_d e_v + γ m g e₃)        (body frame, N)
    e_R as the geometric controller's,  e_w = E Ω_d − Ω,  M_des = −K_R e_R + K_W e_w    (body frame, N·m)

γ = 1 with gravity compensation, 0 without. No feedforward of Ẍ_d or Ω̇_d: a spring and a damper towards the
reference. For a set point,

    V₀ = ½e_xᵀK_pe_x + (m/2)|e_v|² + (1 − γ) m g (z − z_d) + K_R Ψ + ½e_wᵀJe_w,
    V̇₀ = −e_vᵀK_de_v − e_wᵀK_We_w − ξᵀ(W − W_des),   ξ = [Rᵀe_v; e_w]:

negative semi-definite, blind to e_x and e_R.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from .backstepping import _as_gain
from .geometric import rotation_error
from .kernel import KernelSpec
from .position_loop import check_vehicle, force_and_signal_in_body

# Parameter row: m, J (9), K_p (3), K_d (3), K_R, K_W (3), g, γ.
MASS, INERTIA, STIFFNESS, DAMPING, ROTATION_STIFFNESS, RATE_DAMPING = 0, 1, 10, 13, 16, 17
GRAVITY, COMPENSATION = 20, 21
PARAMETERS = 22


@njit(cache=True, _nrt=False)
def impedance_kernel(
    state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray, wrench_out: np.ndarray,
    adaptation_signal_out: np.ndarray, errors_out: np.ndarray,
) -> float:
    """One control step: state (12; Euler angles not read), R body→world, reference (33), p → W_des (body frame),
    ξ, errors [e_x, e_v, e_R, e_w]; returns V₀."""
    mass = p[MASS]
    for i in range(3):
        errors_out[i] = reference[i] - state[i]
        errors_out[3 + i] = reference[3 + i] - state[3 + i]
    f_world = (p[STIFFNESS] * errors_out[0] + p[DAMPING] * errors_out[3],
               p[STIFFNESS + 1] * errors_out[1] + p[DAMPING + 1] * errors_out[4],
               p[STIFFNESS + 2] * errors_out[2] + p[DAMPING + 2] * errors_out[5] + p[COMPENSATION] * mass * p[GRAVITY])
    force_and_signal_in_body(rotation, f_world, errors_out, wrench_out, adaptation_signal_out)
    v0 = -(1.0 - p[COMPENSATION]) * mass * p[GRAVITY] * errors_out[2]  # m g (z − z_d) without compensation
    for i in range(3):
        v0 += 0.5 * p[STIFFNESS + i] * errors_out[i] ** 2 + 0.5 * mass * errors_out[3 + i] ** 2
    e, e_r, psi = rotation_error(rotation, reference[18:27])
    od = (reference[27], reference[28], reference[29])
    for i in range(3):
        e_w = e[3 * i] * od[0] + e[3 * i + 1] * od[1] + e[3 * i + 2] * od[2] - state[9 + i]
        errors_out[6 + i] = e_r[i]
        errors_out[9 + i] = e_w
        adaptation_signal_out[3 + i] = e_w
        wrench_out[3 + i] = -p[ROTATION_STIFFNESS] * e_r[i] + p[RATE_DAMPING + i] * e_w
    v0 += p[ROTATION_STIFFNESS] * psi
    for i in range(3):
        j_e = p[INERTIA + 3 * i] * errors_out[9] + p[INERTIA + 3 * i + 1] * errors_out[10] \
            + p[INERTIA + 3 * i + 2] * errors_out[11]
        v0 += 0.5 * errors_out[9 + i] * j_e
    return v0


@dataclass(frozen=True)
class ImpedanceGains:
    """K_p (N/m) and K_d (N·s/m) per axis, K_R (N·m, scalar), K_W (N·m·s per axis). The defaults match
    backstepping's default gains at hover to first order (stiffness 1 + K₁K₂, damping mK₁ + K₂ for m = 2 kg;
    1 + K₃K₄ and K₄ + J K₃ for the attitude)."""

    kp: float | tuple[float, float, float] = 17.0
    kd: float | tuple[float, float, float] = 12.0
    kr: float = 4.6
    kw: float | tuple[float, float, float] = 0.6


@dataclass(frozen=True, eq=False)  # compared and hashed by identity, as the other plug-ins
class ImpedanceController:
    """The impedance controller for mass m (kg), inertia J (kg·m²), gravity g (m/s²); with or without gravity
    compensation."""

    mass: float
    inertia: np.ndarray
    gains: ImpedanceGains
    gravity_compensation: bool = True
    gravity: float = 9.81

    name = "impedance"
    #: e_x, e_v = Ẋ_d − v, e_R, e_w = E Ω_d − Ω.
    error_fields = (("position_error", 3), ("velocity_error", 3), ("rotation_error", 3),
                    ("angular_velocity_error", 3))

    def __post_init__(self) -> None:
        check_vehicle(self.mass, self.gravity)
        if not (np.isfinite(self.gains.kr) and self.gains.kr > 0.0):
            raise ValueError(f"kr must be positive and finite, got {self.gains.kr!r}")
        g = self.gains
        row = np.concatenate([[self.mass], np.asarray(self.inertia, dtype=np.float64).ravel(), _as_gain("kp", g.kp),
                              _as_gain("kd", g.kd), [g.kr], _as_gain("kw", g.kw),
                              [self.gravity, 1.0 if self.gravity_compensation else 0.0]])
        assert row.size == PARAMETERS
        object.__setattr__(self, "_parameters", row)

    def parameters(self) -> np.ndarray:
        """The parameter row `impedance_kernel` reads (a copy)."""
        return self._parameters.copy()

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and this controller's parameter row."""
        return KernelSpec(impedance_kernel, self.parameters())

    def compute(self, state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, wrench_out: np.ndarray,
                adaptation_signal_out: np.ndarray, errors_out: np.ndarray) -> float:
        """state (12), R body→world (3×3), reference (33) → W_des (6), ξ (6), errors (12); returns V₀."""
        return impedance_kernel(state, rotation, reference, self._parameters, wrench_out, adaptation_signal_out,
                                errors_out)
