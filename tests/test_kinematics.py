"""Euler kinematics: round trips, T·W = I, Ẇ and u̇₂ against finite differences."""

import math

import mujoco
import numpy as np
import pytest

from hexarotor.controllers.backstepping import attitude_virtual_control
from hexarotor.controllers.kinematics import (
    body_rate_matrix,
    body_rate_matrix_derivative,
    euler_rate_matrix,
    rotation_from_euler,
    wrap_angle,
)
from hexarotor.physics.state import euler_from_quaternion, quaternion_from_euler

RNG = np.random.default_rng(7)
ANGLES = [
    np.array([RNG.uniform(-math.pi, math.pi), RNG.uniform(-1.5, 1.5), RNG.uniform(-math.pi, math.pi)])
    for _ in range(25)
]


def matrix(function, *args) -> np.ndarray:
    out = np.empty((3, 3))
    function(*args, out)
    return out


@pytest.mark.parametrize("eta", ANGLES)
def test_quaternion_euler_round_trip_and_rotation_convention(eta: np.ndarray) -> None:
    quat = quaternion_from_euler(eta)
    back = np.empty(3)
    euler_from_quaternion(quat, back)
    np.testing.assert_allclose(back, eta, atol=1e-12)
    mujoco_rotation = np.empty(9)
    mujoco.mju_quat2Mat(mujoco_rotation, quat)
    np.testing.assert_allclose(matrix(rotation_from_euler, eta), mujoco_rotation.reshape(3, 3), atol=1e-12)


def test_rotation_is_rz_ry_rx() -> None:
    phi, theta, psi = 0.3, -0.2, 1.0
    rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(matrix(rotation_from_euler, np.array([phi, theta, psi])), rz @ ry @ rx, atol=1e-15)


@pytest.mark.parametrize("eta", ANGLES)
def test_w_is_the_inverse_of_t(eta: np.ndarray) -> None:
    np.testing.assert_allclose(matrix(euler_rate_matrix, eta) @ matrix(body_rate_matrix, eta), np.eye(3), atol=1e-9)


@pytest.mark.parametrize("eta", ANGLES)
def test_t_maps_body_rates_to_euler_rates(eta: np.ndarray) -> None:
    # η̇ from finite differences of the angles of R(t) = R(η) exp(ω× t) must equal T(η) ω.
    omega = np.array([0.4, -0.7, 0.2])
    h = 1e-6
    angles = []
    for sign in (-1, 1):
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, quaternion_from_euler(eta))
        delta = np.empty(4)
        mujoco.mju_axisAngle2Quat(delta, omega / np.linalg.norm(omega), sign * h * np.linalg.norm(omega))
        quat = np.empty(4)
        mujoco.mju_mulQuat(quat, quaternion_from_euler(eta), delta)
        out = np.empty(3)
        euler_from_quaternion(quat, out)
        angles.append(out)
    eta_dot = (angles[1] - angles[0]) / (2 * h)
    np.testing.assert_allclose(matrix(euler_rate_matrix, eta) @ omega, eta_dot, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("eta", ANGLES)
def test_w_dot_against_finite_differences(eta: np.ndarray) -> None:
    eta_dot = np.array([0.8, -0.5, 1.3])
    h = 1e-6
    numeric = (matrix(body_rate_matrix, eta + h * eta_dot) - matrix(body_rate_matrix, eta - h * eta_dot)) / (2 * h)
    analytic = matrix(body_rate_matrix_derivative, eta, eta_dot)
    np.testing.assert_allclose(analytic, numeric, atol=1e-7)
    # d/dt T⁻¹ = −T⁻¹ Ṫ T⁻¹ (the thesis's −T⁻² is wrong).
    t_dot = (matrix(euler_rate_matrix, eta + h * eta_dot) - matrix(euler_rate_matrix, eta - h * eta_dot)) / (2 * h)
    w = matrix(body_rate_matrix, eta)
    np.testing.assert_allclose(analytic, -w @ t_dot @ w, atol=1e-5 * max(1.0, np.abs(t_dot).max()))


def test_u2_dot_against_finite_differences() -> None:
    k3 = np.array([1.5, 2.0, 2.5])

    def eta(t):  # actual attitude along a smooth path
        return np.array([0.4 * math.sin(1.3 * t), 0.3 * math.cos(0.7 * t) - 0.1, 0.8 * t])

    def eta_dot(t):
        return np.array([0.52 * math.cos(1.3 * t), -0.21 * math.sin(0.7 * t), 0.8])

    def eta_d(t):
        return np.array([0.2 * math.sin(t), -0.3 * math.sin(2 * t), 0.5 * math.cos(0.5 * t)])

    def eta_d_dot(t):
        return np.array([0.2 * math.cos(t), -0.6 * math.cos(2 * t), -0.25 * math.sin(0.5 * t)])

    def eta_d_ddot(t):
        return np.array([-0.2 * math.sin(t), 1.2 * math.sin(2 * t), -0.125 * math.cos(0.5 * t)])

    def u2(t):
        u, u_dot = np.empty(3), np.empty(3)
        attitude_virtual_control(eta(t), eta_dot(t), eta_d(t), eta_d_dot(t), eta_d_ddot(t), eta_d(t) - eta(t), k3,
                                 u, u_dot)
        return u, u_dot

    for t in (0.0, 0.37, 1.9, 4.2):
        h = 1e-5
        numeric = (u2(t + h)[0] - u2(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(u2(t)[1], numeric, atol=1e-8)


@pytest.mark.parametrize(("angle", "wrapped"), [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi),
                                                (3 * math.pi / 2, -math.pi / 2), (-7.0, -7.0 + 2 * math.pi)])
def test_wrap_angle(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
