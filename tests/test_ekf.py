"""The error-state Kalman filter's own steps (hexarotor.estimation.ekf) against NumPy: the covariance propagation
F P Fᵀ + Q with F built block by block from Solà (2017) eq. 270, the scalar updates against the batch Kalman update,
the injection of the error into the nominal state, and the nominal propagation on constant inputs against its
closed form."""

import numpy as np

from hexarotor.estimation import ekf
from hexarotor.estimation.quaternion import quaternion_of_euler, rotation_of_quaternion

RNG = np.random.default_rng(32)
N = ekf.ERROR_SIZE


def cross_matrix(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def filter_row(noise=(0.01, 0.2, 0.001, 0.05)) -> np.ndarray:
    row = ekf.ekf_row(RNG.uniform(0.1, 1.0, N), noise, 0.01)
    a = RNG.normal(size=(N, N))
    row[ekf.E_COVARIANCE:ekf.E_COVARIANCE + N * N] = (a @ a.T + N * np.eye(N)).ravel()  # a full SPD P
    quaternion_of_euler(0.3, -0.2, 1.1, row[ekf.E_QUATERNION:ekf.E_QUATERNION + 4])
    return row


def test_the_covariance_step_is_f_p_f_transposed_plus_q_with_solas_blocks() -> None:
    row = filter_row()
    omega, force, dt = np.array([0.4, -0.7, 1.3]), np.array([0.5, -0.3, 9.9]), 0.004
    row[ekf.E_OMEGA:ekf.E_OMEGA + 3], row[ekf.E_FORCE:ekf.E_FORCE + 3] = omega, force
    row[ekf.E_ELAPSED] = dt
    p = row[ekf.E_COVARIANCE:ekf.E_COVARIANCE + N * N].reshape(N, N).copy()
    r = np.empty(9)
    rotation_of_quaternion(row[ekf.E_QUATERNION:ekf.E_QUATERNION + 4], r)
    r = r.reshape(3, 3)
    f = np.eye(N)
    f[0:3, 3:6] = dt * np.eye(3)
    f[3:6, 6:9] = -r @ cross_matrix(force) * dt
    f[3:6, 12:15] = -r * dt
    f[6:9, 6:9] = np.eye(3) - cross_matrix(omega) * dt
    f[6:9, 9:12] = -dt * np.eye(3)
    q = np.diag(np.concatenate([np.zeros(3), np.full(3, 0.2 ** 2), np.full(3, 0.01 ** 2), np.full(3, 0.001 ** 2),
                                np.full(3, 0.05 ** 2)]) * dt)
    ekf.ekf_propagate_covariance(row)
    expected = f @ p @ f.T + q
    np.testing.assert_allclose(row[ekf.E_COVARIANCE:ekf.E_COVARIANCE + N * N].reshape(N, N), expected, rtol=1e-12,
                               atol=1e-12)
    assert row[ekf.E_ELAPSED] == 0.0


def test_scalar_updates_in_sequence_equal_the_batch_kalman_update() -> None:
    """Three independent measurements (a position component, a velocity component, a general row), fused one at a
    time with the error carried along, give the batch update: δx = K y, P = (I − K H) P, K = P Hᵀ (H P Hᵀ + R)⁻¹."""
    row = filter_row()
    p = row[ekf.E_COVARIANCE:ekf.E_COVARIANCE + N * N].reshape(N, N).copy()
    h = np.zeros((3, N))
    h[0, 1], h[1, 4] = 1.0, 1.0
    h[2] = RNG.normal(size=N)
    y, variances = np.array([0.3, -0.2, 0.5]), np.array([0.04, 0.01, 0.09])
    ekf.ekf_fuse_component(row, 1, y[0], variances[0])
    ekf.ekf_fuse_component(row, 4, y[1], variances[1])
    ekf.ekf_clear_row(row)
    row[ekf.E_H:ekf.E_H + N] = h[2]
    ekf.ekf_fuse(row, y[2], variances[2])
    gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + np.diag(variances))
    np.testing.assert_allclose(row[ekf.E_ERROR:ekf.E_ERROR + N], gain @ y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(row[ekf.E_COVARIANCE:ekf.E_COVARIANCE + N * N].reshape(N, N),
                               (np.eye(N) - gain @ h) @ p, rtol=1e-9, atol=1e-12)


def test_the_nominal_state_on_constant_inputs_follows_its_closed_form() -> None:
    """Level, no rotation, a constant specific force f: v(t) = v₀ + (f − g e₃) t, p(t) = p₀ + v₀ t + ½ (f − g e₃) t²
    (the trapezoid is exact on a linear velocity)."""
    row = ekf.ekf_row(np.ones(N), (0.01, 0.1, 0.001, 0.01), 0.01)
    row[ekf.E_VELOCITY:ekf.E_VELOCITY + 3] = [1.0, -2.0, 0.5]
    force = np.array([0.3, 0.2, 9.81 + 0.7])
    for _ in range(1000):
        ekf.ekf_predict(row, np.zeros(3), force, 0.001)
    acceleration = force - [0.0, 0.0, 9.81]
    start = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(row[ekf.E_VELOCITY:ekf.E_VELOCITY + 3], start + acceleration, rtol=1e-12)
    np.testing.assert_allclose(row[ekf.E_POSITION:ekf.E_POSITION + 3], start + 0.5 * acceleration, rtol=1e-10)
    np.testing.assert_allclose(row[ekf.E_QUATERNION:ekf.E_QUATERNION + 4], [1.0, 0.0, 0.0, 0.0], atol=1e-15)


def test_injecting_the_error_moves_the_nominal_state_and_resets_it() -> None:
    row = filter_row()
    q0 = row[ekf.E_QUATERNION:ekf.E_QUATERNION + 4].copy()
    dx = RNG.normal(size=N) * 1e-3
    row[ekf.E_ERROR:ekf.E_ERROR + N] = dx
    before = row[0:16].copy()
    ekf.ekf_inject(row)
    np.testing.assert_allclose(row[0:6], before[0:6] + dx[0:6], rtol=1e-15)
    np.testing.assert_allclose(row[10:16], before[10:16] + dx[9:15], rtol=1e-15)
    angle = np.linalg.norm(dx[6:9])
    delta = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * dx[6:9] / angle])
    w, x, y, z = q0
    left = np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])  # q ⊗ ·
    np.testing.assert_allclose(row[ekf.E_QUATERNION:ekf.E_QUATERNION + 4], left @ delta, rtol=1e-12, atol=1e-15)
    assert not row[ekf.E_ERROR:ekf.E_ERROR + N].any()
