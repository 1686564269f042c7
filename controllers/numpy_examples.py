"""A controller and an allocator written in plain NumPy (no numba, allocation allowed): the templates for a law of
your own. A batch with one of them runs in the interpreter, at Python speed (≈ hundreds of µs a control step
instead of ≈ 1 µs), which is fine for developing a law; port it to a numba kernel (docs/architecture.md) to fly
campaigns. Neither is registered by default: docs/architecture.md registers them, as a user's module would (this
package never imports the simulator).

Stage signatures (hexarotor.controllers.kernel): the functions are module-level and take the flat parameter row
the object's `kernel()` hands over with them.
"""

import numpy as np

from .kernel import KernelSpec
from .state_layout import ATTITUDE, POSITION, REF_ACCELERATION, REF_POSITION, REF_VELOCITY, VELOCITY


def pd_numpy_kernel(measured: np.ndarray, rotation: np.ndarray, reference: np.ndarray, p: np.ndarray,
                    wrench_out: np.ndarray, xi_out: np.ndarray, errors_out: np.ndarray) -> float:
    """A PD position loop with gravity compensation and a PD attitude loop on the ZYX angles (yaw wrapped):
        F = Rᵀ m (Ẍ_d + k_p e_x + k_d ė_x + g e₃),  M = J (k_R e_η − k_ω ω),  e = desired − actual.
    p = [m, J (9, row-major), g, k_p, k_d, k_R, k_ω]. ξ = [Rᵀ ė_x; −ω] (what an adaptive allocator adapts with);
    errors: e_x (3), e_η (3). Returns V₀ = ½|e_x|² + ½|ė_x|²/k_p (a diagnostic here, not a proof)."""
    mass, inertia, gravity = p[0], p[1:10].reshape(3, 3), p[10]
    kp, kd, kr, kw = p[11], p[12], p[13], p[14]
    position_error = reference[REF_POSITION] - measured[POSITION]
    velocity_error = reference[REF_VELOCITY] - measured[VELOCITY]
    force_world = mass * (reference[REF_ACCELERATION] + kp * position_error + kd * velocity_error
                          + np.array([0.0, 0.0, gravity]))
    attitude_error = reference[9:12] - measured[ATTITUDE]
    attitude_error = (attitude_error + np.pi) % (2 * np.pi) - np.pi
    body_rates = measured[9:12]
    wrench_out[:3] = rotation.T @ force_world
    wrench_out[3:] = inertia @ (kr * attitude_error - kw * body_rates)
    xi_out[:3] = rotation.T @ velocity_error
    xi_out[3:] = -body_rates
    errors_out[:3] = position_error
    errors_out[3:] = attitude_error
    return float(0.5 * position_error @ position_error + 0.5 * velocity_error @ velocity_error / kp)


class PdNumpyController:
    """The PD law of `pd_numpy_kernel` with gains k_p (1/s²), k_d (1/s), k_R (1/s²), k_ω (1/s)."""

    name = "pd_numpy"
    error_fields = (("position_error", 3), ("attitude_error", 3))

    def __init__(self, mass: float, inertia: np.ndarray, gravity: float, kp: float = 4.0, kd: float = 4.0,
                 kr: float = 60.0, kw: float = 14.0) -> None:
        self.row = np.array([mass, *np.asarray(inertia, dtype=float).ravel(), gravity, kp, kd, kr, kw])

    def kernel(self) -> KernelSpec:
        return KernelSpec(pd_numpy_kernel, self.row.copy())


def pinv_numpy_kernel(wrench: np.ndarray, xi: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
                      effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray,
                      estimate_out: np.ndarray) -> None:
    """λ = B⁺ W_des with B⁺ recomputed by NumPy at every step (B 6×N row-major in p), clipped to nothing: the
    engine applies the thrust limits. No estimate (NaN)."""
    matrix = p.reshape(6, -1)
    thrust_out[:] = np.linalg.pinv(matrix) @ wrench
    estimate_out[:] = np.nan


class PinvNumpyAllocator:
    """λ = B⁺ W_des in NumPy: the nominal allocation, as a template for an allocator of your own."""

    name = "pinv_numpy"
    has_estimate = False
    knows_effectiveness = False

    def __init__(self, allocation_matrix: np.ndarray) -> None:
        self.allocation_matrix = np.asarray(allocation_matrix, dtype=float)

    def reset(self) -> None:
        """No state."""

    def internal_state(self) -> np.ndarray:
        return np.empty(0)

    def kernel(self) -> KernelSpec:
        return KernelSpec(pinv_numpy_kernel, self.allocation_matrix.ravel().copy())

