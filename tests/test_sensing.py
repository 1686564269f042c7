"""The frame conventions of `sense()` against MuJoCo's own quantities: the body's xpos and xmat, the IMU site's
gyro and framequat sensors, and the body velocity MuJoCo computes (mj_objectVelocity), at random tumbling states."""

import math

import mujoco
import numpy as np
import pytest

from hexarotor.controllers.kinematics import rotation_from_euler
from hexarotor.physics.sensors import GaussianSensors, gaussian_kernel
from hexarotor.physics.state import sense
from hexarotor.vehicle.model import VEHICLE_BODY, build_model

RNG = np.random.default_rng(5)


def random_state() -> tuple[np.ndarray, np.ndarray]:
    quat = RNG.normal(size=4)
    quat /= np.linalg.norm(quat)
    return np.concatenate([RNG.normal(0, 2, 3), quat]), np.concatenate([RNG.normal(0, 3, 3), RNG.normal(0, 5, 3)])


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


@pytest.mark.parametrize("seed", range(20))
def test_sensed_state_matches_mujoco(model: mujoco.MjModel, seed: int) -> None:
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = random_state()
    mujoco.mj_forward(model, data)
    body = model.body(VEHICLE_BODY).id
    state, measured, rotation = np.empty(12), np.empty(12), np.empty((3, 3))
    cos_theta = sense(data.qpos, data.qvel, state)
    gaussian_kernel(state, RNG.normal(size=12), np.zeros(12), measured)  # the default sensors: exact
    rotation_from_euler(measured[6:9], rotation)  # as the engine's kernel does

    np.testing.assert_allclose(state[0:3], data.xpos[body], atol=1e-12)  # world position
    np.testing.assert_allclose(rotation, data.xmat[body].reshape(3, 3), atol=1e-9)  # R body → world
    velocity = np.empty(6)  # [angular; linear] in the world frame at the body's origin
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
    np.testing.assert_allclose(state[3:6], velocity[3:6], atol=1e-12)  # world-frame linear velocity
    np.testing.assert_allclose(rotation @ state[9:12], velocity[0:3], atol=1e-9)  # body rates, rotated to world
    np.testing.assert_allclose(state[9:12], data.sensor("body_gyro").data, atol=1e-12)  # IMU at the CoM
    frame_quat = data.sensor("body_quat").data
    expected = np.empty(9)
    mujoco.mju_quat2Mat(expected, frame_quat)
    np.testing.assert_allclose(rotation, expected.reshape(3, 3), atol=1e-9)
    assert cos_theta == pytest.approx(abs(math.cos(state[7])), abs=1e-15)
    np.testing.assert_array_equal(measured, state)  # no noise: measured is the truth


def test_gaussian_noise_is_sigma_times_the_draws_added_to_the_truth(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = random_state()
    state = np.empty(12)
    sense(data.qpos, data.qvel, state)
    sensors = GaussianSensors(tuple(RNG.uniform(0.0, 1e-2, 12)))
    spec = sensors.kernel()
    draws, measured = RNG.normal(size=12), np.empty(12)
    spec.function(state, draws, spec.parameters, measured)
    np.testing.assert_allclose(measured, state + np.asarray(sensors.std) * draws, atol=1e-15)
    assert sensors.draws == 12 and GaussianSensors().draws == 0


def test_a_state_that_is_not_finite_is_reported(model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qvel[4] = np.nan
    assert sense(data.qpos, data.qvel, np.empty(12)) == -1.0
