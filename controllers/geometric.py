"""Geometric tracking controller on SE(3) for the fully actuated vehicle: no Euler angles, no singularity
(docs/equations.md, "The geometric controller", derives it step by step).

Position: the backstepping position loop (controllers.position_loop), which never used Euler angles.
Attitude, with E = RᵀR_d, the attitude error e_R = ½(R_dᵀR − RᵀR_d)^∨, Ω_r = E Ω_d and e_Ω = Ω − Ω_r:

    u₂ = Ω_r − K₃e_R,   e₂ = u₂ − Ω,   u̇₂ = −Ω × Ω_r + E Ω̇_d − K₃ C e_Ω,   C = ½(tr(E) I − E)  (ė_R = C e_Ω)
    M_des = J u̇₂ + Ω × JΩ − e_R + K₄e₂                                              (body frame, N·m)

V₀ = ½|e_x|² + (m/2)|e₁|² + Ψ + ½e₂ᵀJe₂ with Ψ = ½ tr(I − R_dᵀR) ∈ [0, 2]; V̇₀ = −e_xᵀK₁e_x − e₁ᵀK₂e₁ − e_RᵀK₃e_R
− e₂ᵀK₄e₂ − ξᵀ(W − W_des) with ξ = [Rᵀe₁; e₂], the same signal as backstepping's, so every allocator works with it.
Near hover (level, at rest, a slow reference), e_R ≈ −e_η and the law is backstepping's to first order.
"""

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .backstepping import BacksteppingGains, _as_gain
from .kernel import KernelSpec
from .position_loop import K3, K4, check_vehicle, position_loop, rigid_body_terms

PARAMETERS = 23  # m, J (9), K₁…K₄ (3 each), g: the position loop's offsets


@njit(cache=True, inline="always")
def rotation_error(r: np.ndarray, rd: np.ndarray) -> tuple:
    """E = RᵀR_d (9, row-major), e_R = ½(Eᵀ − E)^∨ (3) and Ψ = ½(3 − tr E): r is 3×3, rd 9 entries row-major."""
    e = (r[0, 0] * rd[0] + r[1, 0] * rd[3] + r[2, 0] * rd[6],
         r[0, 0] * rd[1] + r[1, 0] * rd[4] + r[2, 0] * rd[7],
         r[0, 0] * rd[2] + r[1, 0] * rd[5] + r[2, 0] * rd[8],
         r[0, 1] * rd[0] + r[1, 1] * rd[3] + r[2, 1] * rd[6],
         r[0, 1] * rd[1] + r[1, 1] * rd[4] + r[2, 1] * rd[7],
         r[0, 1] * rd[2] + r[1, 1] * rd[5] + r[2, 1] * rd[8],
         r[0, 2] * rd[0] + r[1, 2] * rd[3] + r[2, 2] * rd[6],
         r[0, 2] * rd[1] + r[1, 2] * rd[4] + r[2, 2] * rd[7],
         r[0, 2] * rd[2] + r[1, 2] * rd[5] + r[2, 2] * rd[8])
    e_r = (0.5 * (e[5] - e[7]), 0.5 * (e[6] - e[2]), 0.5 * (e[1] - e[3]))
    return e, e_r, 0.5 * (3.0 - e[0] - e[4] - e[8])


@njit(cache=True, _nrt=False)
def geometric_kernel(
    state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray, wrench_out: np.ndarray,
    adaptation_signal_out: np.ndarray, errors_out: np.ndarray,
) -> float:
    """One control step: state (12; its Euler angles are not read), R body→world, reference (33; its rotation form),
    p → W_des (body frame), ξ, errors [e_x, e₁, e_R, e₂]; returns V₀."""
    v0 = position_loop(state, rotation, reference, p, wrench_out, adaptation_signal_out, errors_out)
    e, e_r, psi = rotation_error(rotation, reference[18:27])
    omega = (state[9], state[10], state[11])
    od = (reference[27], reference[28], reference[29])
    od_dot = (reference[30], reference[31], reference[32])
    omega_r = (e[0] * od[0] + e[1] * od[1] + e[2] * od[2],
               e[3] * od[0] + e[4] * od[1] + e[5] * od[2],
               e[6] * od[0] + e[7] * od[1] + e[8] * od[2])
    e_omega = (omega[0] - omega_r[0], omega[1] - omega_r[1], omega[2] - omega_r[2])
    half_trace = 0.5 * (e[0] + e[4] + e[8])
    e_r_dot = (half_trace * e_omega[0] - 0.5 * (e[0] * e_omega[0] + e[1] * e_omega[1] + e[2] * e_omega[2]),
               half_trace * e_omega[1] - 0.5 * (e[3] * e_omega[0] + e[4] * e_omega[1] + e[5] * e_omega[2]),
               half_trace * e_omega[2] - 0.5 * (e[6] * e_omega[0] + e[7] * e_omega[1] + e[8] * e_omega[2]))
    cross = (omega[1] * omega_r[2] - omega[2] * omega_r[1],
             omega[2] * omega_r[0] - omega[0] * omega_r[2],
             omega[0] * omega_r[1] - omega[1] * omega_r[0])
    u2 = (omega_r[0] - p[K3] * e_r[0], omega_r[1] - p[K3 + 1] * e_r[1], omega_r[2] - p[K3 + 2] * e_r[2])
    u2_dot = (
        -cross[0] + e[0] * od_dot[0] + e[1] * od_dot[1] + e[2] * od_dot[2] - p[K3] * e_r_dot[0],
        -cross[1] + e[3] * od_dot[0] + e[4] * od_dot[1] + e[5] * od_dot[2] - p[K3 + 1] * e_r_dot[1],
        -cross[2] + e[6] * od_dot[0] + e[7] * od_dot[1] + e[8] * od_dot[2] - p[K3 + 2] * e_r_dot[2],
    )
    j, gyroscopic = rigid_body_terms(p, omega)
    for i in range(3):
        e_2 = u2[i] - omega[i]
        errors_out[6 + i] = e_r[i]
        errors_out[9 + i] = e_2
        adaptation_signal_out[3 + i] = e_2
        wrench_out[3 + i] = (j[3 * i] * u2_dot[0] + j[3 * i + 1] * u2_dot[1] + j[3 * i + 2] * u2_dot[2]
                             + gyroscopic[i] - e_r[i] + p[K4 + i] * e_2)
    v0 += psi
    for i in range(3):
        e_2j = j[3 * i] * errors_out[9] + j[3 * i + 1] * errors_out[10] + j[3 * i + 2] * errors_out[11]
        v0 += 0.5 * errors_out[9 + i] * e_2j
    return v0


@dataclass(frozen=True, eq=False)  # compared and hashed by identity, as the other plug-ins
class GeometricController:
    """The SE(3) tracking controller for a vehicle of mass m (kg), inertia J (kg·m²), under gravity g (m/s²);
    gains K₁…K₄ as backstepping's (K₃ in 1/s on e_R, K₄ in N·m·s on e₂)."""

    mass: float
    inertia: np.ndarray
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    gravity: float = 9.81

    name = "geometric"
    #: The tracking errors `compute` writes, in order: e_x, e₁ = u₁ − v, e_R (dimensionless), e₂ = u₂ − Ω.
    error_fields = (("position_error", 3), ("velocity_error", 3), ("rotation_error", 3),
                    ("angular_velocity_error", 3))

    def __post_init__(self) -> None:
        check_vehicle(self.mass, self.gravity)
        g = self.gains
        row = np.concatenate([[self.mass], np.asarray(self.inertia, dtype=np.float64).ravel(),
                              _as_gain("k1", g.k1), _as_gain("k2", g.k2), _as_gain("k3", g.k3),
                              _as_gain("k4", g.k4), [self.gravity]])
        assert row.size == PARAMETERS
        object.__setattr__(self, "_parameters", row)

    def parameters(self) -> np.ndarray:
        """The parameter row `geometric_kernel` reads (a copy)."""
        return self._parameters.copy()

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and this controller's parameter row."""
        return KernelSpec(geometric_kernel, self.parameters())

    def compute(self, state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, wrench_out: np.ndarray,
                adaptation_signal_out: np.ndarray, errors_out: np.ndarray) -> float:
        """state (12), R body→world (3×3), reference (33) → W_des (6), ξ (6), errors (12); returns V₀."""
        return geometric_kernel(state, rotation, reference, self._parameters, wrench_out, adaptation_signal_out,
                                errors_out)
