"""Every term of the backstepping law, checked through the error dynamics it is designed to produce, with MuJoCo's
own accelerations as the truth (no integration, so the identities hold to round-off):

    m ė₁ = −e_x − K₂ e₁            (position; ė₁ = u̇₁ − v̇, u̇₁ = Ẍ_d + K₁(Ẋ_d − v), world frame)
    J ė₂ = −T(η)ᵀ e_η − K₄ e₂      (attitude; ė₂ = u̇₂ − ω̇, body frame)

at random states with large body rates (so ω × Jω matters) and random references, the thrusts B⁻¹ W_des applied by
MuJoCo to ideal actuators. u̇₂ is taken here by a central finite difference of u₂ = W(η)(η̇_d + K₃ e_η) along the
motion, not from the controller. Dropping or mis-signing any term of F_des or M_des (gravity, m Ẍ_d, m K₁ ė_x,
e_x, K₂ e₁, J u̇₂, ω × Jω, Tᵀ e_η, K₄ e₂, the Rᵀ rotation) breaks one of the two identities.
"""

import math

import mujoco
import numpy as np
import pytest

from hexarotor.controllers.backstepping import BacksteppingController, BacksteppingGains
from hexarotor.controllers.kinematics import rotation_from_euler
from hexarotor.physics.state import quaternion_from_euler, sense
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import VehicleOverrides, build_model

GAINS = BacksteppingGains(k1=(1.5, 2.0, 2.5), k2=(7.0, 8.0, 9.0), k3=(5.0, 6.0, 7.0), k4=(0.5, 0.6, 0.7))
K1, K2, K3, K4 = (np.asarray(k) for k in (GAINS.k1, GAINS.k2, GAINS.k3, GAINS.k4))
RNG = np.random.default_rng(11)


def body_rate_matrix(eta: np.ndarray) -> np.ndarray:
    """W(η) with ω = W η̇ (ZYX Euler, body rates), typed from its definition."""
    phi, theta = eta[0], eta[1]
    return np.array([[1.0, 0.0, -math.sin(theta)],
                     [0.0, math.cos(phi), math.sin(phi) * math.cos(theta)],
                     [0.0, -math.sin(phi), math.cos(phi) * math.cos(theta)]])


def wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def random_case() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qpos (7), qvel (6), reference (18): a tumbling vehicle (|ω| up to ≈ 15 rad/s) far from its reference."""
    eta = np.array([RNG.uniform(-1.2, 1.2), RNG.uniform(-1.2, 1.2), RNG.uniform(-math.pi, math.pi)])
    qpos = np.concatenate([RNG.normal(0.0, 1.0, 3), quaternion_from_euler(eta)])
    qvel = np.concatenate([RNG.normal(0.0, 2.0, 3), RNG.normal(0.0, 6.0, 3)])
    reference = np.concatenate([
        RNG.normal(0.0, 1.0, 3), RNG.normal(0.0, 1.0, 3), RNG.normal(0.0, 2.0, 3),  # X_d, Ẋ_d, Ẍ_d
        RNG.uniform(-0.8, 0.8, 3), RNG.normal(0.0, 1.0, 3), RNG.normal(0.0, 2.0, 3),  # η_d, η̇_d, η̈_d
    ])
    return qpos, qvel, reference


@pytest.fixture(scope="module")
def plant():
    model = build_model(VehicleOverrides(motor_time_constant=0.0, thrust_limits=False))
    vehicle = read_vehicle(model)
    controller = BacksteppingController(vehicle.mass, vehicle.inertia, GAINS)
    return model, mujoco.MjData(model), vehicle, controller


def closed_loop_at(plant, qpos, qvel, reference):
    """Apply B⁻¹ W_des for this state; return the sensed state, errors and MuJoCo's accelerations."""
    model, data, vehicle, controller = plant
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = qpos, qvel
    state, rotation = np.empty(12), np.empty((3, 3))
    sense(data.qpos, data.qvel, state)
    rotation_from_euler(state[6:9], rotation)
    wrench, xi, errors = np.empty(6), np.empty(6), np.empty(12)
    controller.compute(state, rotation, reference, wrench, xi, errors)
    data.ctrl[vehicle.actuator_ids] = np.linalg.solve(vehicle.allocation_matrix, wrench)
    mujoco.mj_forward(model, data)
    return state, errors, xi, data.qacc.copy()


def u2_dot_by_finite_difference(state: np.ndarray, reference: np.ndarray, step: float = 1e-6) -> np.ndarray:
    eta, omega = state[6:9], state[9:12]
    eta_dot = np.linalg.solve(body_rate_matrix(eta), omega)

    def u2(s: float) -> np.ndarray:
        eta_d = reference[9:12] + s * reference[12:15] + 0.5 * s * s * reference[15:18]
        eta_d_dot = reference[12:15] + s * reference[15:18]
        at = eta + s * eta_dot
        return body_rate_matrix(at) @ (eta_d_dot + K3 * wrap(eta_d - at))

    return (u2(step) - u2(-step)) / (2 * step)


CASES = [random_case() for _ in range(40)]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_position_error_dynamics(plant, case: int) -> None:
    qpos, qvel, reference = CASES[case]
    _state, errors, _, qacc = closed_loop_at(plant, qpos, qvel, reference)
    mass = plant[2].mass
    e_x, e_1 = errors[0:3], errors[3:6]
    np.testing.assert_allclose(e_x, reference[0:3] - qpos[0:3], atol=1e-12)
    np.testing.assert_allclose(e_1, reference[3:6] + K1 * e_x - qvel[0:3], atol=1e-12)
    u1_dot = reference[6:9] + K1 * (reference[3:6] - qvel[0:3])
    np.testing.assert_allclose(mass * (u1_dot - qacc[0:3]), -e_x - K2 * e_1, atol=1e-9)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_attitude_error_dynamics(plant, case: int) -> None:
    qpos, qvel, reference = CASES[case]
    state, errors, _xi, qacc = closed_loop_at(plant, qpos, qvel, reference)
    inertia = plant[2].inertia
    eta, omega = state[6:9], state[9:12]
    e_eta, e_2 = errors[6:9], errors[9:12]
    np.testing.assert_allclose(e_eta, wrap(reference[9:12] - eta), atol=1e-12)
    u2 = body_rate_matrix(eta) @ (reference[12:15] + K3 * e_eta)
    np.testing.assert_allclose(e_2, u2 - omega, atol=1e-12)
    euler_rate = np.linalg.inv(body_rate_matrix(eta))  # T(η)
    lhs = inertia @ (u2_dot_by_finite_difference(state, reference) - qacc[3:6])
    np.testing.assert_allclose(lhs, -euler_rate.T @ e_eta - K4 * e_2, atol=1e-7)  # measured ≤ 7e-10
    # The body rates are large enough that the gyroscopic term is far above the tolerance.
    assert np.linalg.norm(np.cross(omega, inertia @ omega)) > 1e-2


def test_adaptation_signal_is_r_transpose_e1_and_e2(plant) -> None:
    qpos, qvel, reference = CASES[0]
    _state, errors, xi, _ = closed_loop_at(plant, qpos, qvel, reference)
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, qpos[3:7])
    np.testing.assert_allclose(xi, np.concatenate([rotation.reshape(3, 3).T @ errors[3:6], errors[9:12]]),
                               atol=1e-12)
