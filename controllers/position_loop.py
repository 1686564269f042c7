"""What the controllers share: the position loop (backstepping in the world frame; it has no attitude singularity),

    e_x = X_d − X,  u₁ = Ẋ_d + K₁e_x,  e₁ = u₁ − v,
    F_des = Rᵀ(m Ẍ_d + m K₁(Ẋ_d − v) + m g e₃ + e_x + K₂e₁)        (body frame, N),   ξ_F = Rᵀe₁,

with V_x = ½|e_x|² + (m/2)|e₁|² and V̇_x = −e_xᵀK₁e_x − e₁ᵀK₂e₁ − ξ_Fᵀ(F − F_des) for a delivered force F; and
the rigid body's J and gyroscopic term ω × Jω.
"""

import numpy as np
from numba import njit

# The controllers' parameter rows begin alike: m, J (row-major), K₁…K₄ (3 each), g.
MASS, INERTIA, K1, K2, K3, K4, GRAVITY = 0, 1, 10, 13, 16, 19, 22


@njit(cache=True, inline="always")
def position_loop(state: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray,
                  wrench_out: np.ndarray, adaptation_signal_out: np.ndarray, errors_out: np.ndarray) -> float:
    """Writes e_x, e₁ (errors_out[0:6]), F_des (wrench_out[0:3]) and ξ_F (adaptation_signal_out[0:3]); returns V_x.
    Layouts: controllers.state_layout; p: the offsets above."""
    mass = p[MASS]
    for i in range(3):
        errors_out[i] = reference[i] - state[i]
        errors_out[3 + i] = reference[3 + i] + p[K1 + i] * errors_out[i] - state[3 + i]
    f_world = (
        mass * reference[6] + mass * p[K1] * (reference[3] - state[3]) + errors_out[0] + p[K2] * errors_out[3],
        mass * reference[7] + mass * p[K1 + 1] * (reference[4] - state[4]) + errors_out[1] + p[K2 + 1] * errors_out[4],
        mass * reference[8] + mass * p[K1 + 2] * (reference[5] - state[5]) + errors_out[2] + p[K2 + 2] * errors_out[5]
        + mass * p[GRAVITY],
    )
    force_and_signal_in_body(rotation, f_world, errors_out, wrench_out, adaptation_signal_out)
    v_x = 0.0
    for i in range(3):
        v_x += 0.5 * errors_out[i] ** 2 + 0.5 * mass * errors_out[3 + i] ** 2
    return v_x


@njit(cache=True, inline="always")
def force_and_signal_in_body(rotation: np.ndarray, f_world: tuple, errors_out: np.ndarray, wrench_out: np.ndarray,
                             adaptation_signal_out: np.ndarray) -> None:
    """F_des = Rᵀ f_world (wrench_out[0:3]) and ξ_F = Rᵀ times the velocity error errors_out[3:6] (world)."""
    for i in range(3):
        wrench_out[i] = rotation[0, i] * f_world[0] + rotation[1, i] * f_world[1] + rotation[2, i] * f_world[2]
        adaptation_signal_out[i] = (
            rotation[0, i] * errors_out[3] + rotation[1, i] * errors_out[4] + rotation[2, i] * errors_out[5]
        )


def check_vehicle(mass: float, gravity: float) -> None:
    """ValueError unless m > 0 (kg) and g ≥ 0 (m/s²), both finite: what every controller is built from."""
    if not (np.isfinite(mass) and mass > 0.0):
        raise ValueError(f"mass must be positive, got {mass!r}")
    if not (np.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be a non-negative number (m/s²), got {gravity!r}")


@njit(cache=True, inline="always")
def rigid_body_terms(p: np.ndarray, omega: tuple) -> tuple:
    """(J as 9 row-major entries from p[INERTIA:], ω × Jω) for body rates ω (rad/s): kept in registers."""
    j = (p[INERTIA], p[INERTIA + 1], p[INERTIA + 2], p[INERTIA + 3], p[INERTIA + 4], p[INERTIA + 5],
         p[INERTIA + 6], p[INERTIA + 7], p[INERTIA + 8])
    j_omega = (j[0] * omega[0] + j[1] * omega[1] + j[2] * omega[2],
               j[3] * omega[0] + j[4] * omega[1] + j[5] * omega[2],
               j[6] * omega[0] + j[7] * omega[1] + j[8] * omega[2])
    gyroscopic = (omega[1] * j_omega[2] - omega[2] * j_omega[1],
                  omega[2] * j_omega[0] - omega[0] * j_omega[2],
                  omega[0] * j_omega[1] - omega[1] * j_omega[0])
    return j, gyroscopic
