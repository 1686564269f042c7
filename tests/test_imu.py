"""The IMU's measurement and errors (hexarotor.sensing.imu) against independent computations: MuJoCo's own gyro
and accelerometer sensors at a site through a tumbling flight, the Allan deviation of the drawn errors, and the
deterministic error terms by hand."""

import math

import mujoco
import numpy as np
import pytest

from hexarotor.sensing.imu import IMU_DRAWS, ImuErrors, imu_rotation, imu_sample, specific_force
from hexarotor.vehicle.builder import VEHICLE_BODY
from hexarotor.vehicle.model import build_spec

#: An IMU away from the centre of mass and turned, so that every lever-arm term and the frame change matter.
IMU_POSITION = np.array([0.07, -0.04, 0.03])
IMU_ORIENTATION_DEG = (10.0, -20.0, 35.0)


def tumbling_model() -> mujoco.MjModel:
    """The thesis vehicle with a site at IMU_POSITION, turned by IMU_ORIENTATION_DEG, carrying MuJoCo's gyro and
    accelerometer."""
    spec = build_spec()
    body = next(b for b in spec.bodies if b.name == VEHICLE_BODY)
    quaternion = np.empty(4)
    mujoco.mju_mat2Quat(quaternion, imu_rotation(IMU_ORIENTATION_DEG).ravel())
    body.add_site(name="test_imu", pos=IMU_POSITION, quat=quaternion)
    for name, kind in (("test_gyro", mujoco.mjtSensor.mjSENS_GYRO),
                       ("test_accelerometer", mujoco.mjtSensor.mjSENS_ACCELEROMETER)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="test_imu")
    return spec.compile()


def test_the_measurement_equals_mujocos_sensors_through_a_tumbling_flight() -> None:
    """At 400 states of a tumble (body rates up to ≈ 8 rad/s, unequal thrusts, so a, α and ω × (ω × r) are all
    large), f = Rᵀ(a − g) + α × r + ω × (ω × r) and ω, turned into the IMU frame, equal MuJoCo's accelerometer and
    gyro at the site to 1e-9. a and α are the free joint's qacc (the body's origin is its centre of mass)."""
    model = tumbling_model()
    data = mujoco.MjData(model)
    assert np.all(model.body(VEHICLE_BODY).ipos == 0.0)
    data.qpos[0:3] = (0.0, 0.0, 5.0)
    data.qvel[3:6] = (4.0, -3.0, 6.0)
    data.ctrl[:] = np.linspace(0.5, 7.0, model.nu)
    gyro, accelerometer = model.sensor("test_gyro").adr[0], model.sensor("test_accelerometer").adr[0]
    turn = imu_rotation(IMU_ORIENTATION_DEG)  # IMU → body
    largest = np.zeros(3)
    for _ in range(400):
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)  # qacc and the sensors of this state
        rotation = data.xmat[model.body(VEHICLE_BODY).id].reshape(3, 3)
        rates, acceleration, angular = data.qvel[3:6], data.qacc[0:3], data.qacc[3:6]
        force = specific_force(rotation, acceleration, rates, angular, IMU_POSITION)
        np.testing.assert_allclose(turn.T @ force, data.sensordata[accelerometer:accelerometer + 3], rtol=0,
                                   atol=1e-9)
        np.testing.assert_allclose(turn.T @ rates, data.sensordata[gyro:gyro + 3], rtol=0, atol=1e-9)
        largest = np.maximum(largest, [np.linalg.norm(rates), np.linalg.norm(np.cross(angular, IMU_POSITION)),
                                       np.linalg.norm(np.cross(rates, np.cross(rates, IMU_POSITION)))])
    assert largest[0] > 7.0 and largest[1] > 0.1 and largest[2] > 1.0  # every term mattered


def test_free_fall_reads_zero_and_standing_level_reads_g_up() -> None:
    level, zero = np.eye(3), np.zeros(3)
    np.testing.assert_array_equal(specific_force(level, [0.0, 0.0, -9.81], zero, zero, IMU_POSITION), zero)
    np.testing.assert_array_equal(specific_force(level, zero, zero, zero, IMU_POSITION), [0.0, 0.0, 9.81])


def overlapping_allan_deviation(samples: np.ndarray, rate: float, clusters: np.ndarray) -> np.ndarray:
    """The overlapping Allan deviation (IEEE Std 952) of a rate signal sampled at `rate` (Hz), at τ = m / rate for
    each cluster size m: from the integrated signal θ, σ²(τ) = Σ (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² (n − 2m))."""
    theta = np.concatenate([[0.0], np.cumsum(samples) / rate])
    result = []
    for m in clusters:
        tau = m / rate
        second = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
        result.append(math.sqrt(np.sum(second ** 2) / (2.0 * tau ** 2 * second.size)))
    return np.array(result)


def test_the_allan_deviation_recovers_the_noise_densities_and_random_walks() -> None:
    """A still IMU sampled at 200 Hz for two hours: where white noise dominates (τ = 0.05 s) the Allan deviation is
    N / √τ, where the bias random walk does (τ = 20 s) K √(τ / 3), each within 10 % (the σ(τ) of both is included:
    at each τ the other term adds in quadrature). BMI088-like densities; random walks large enough to dominate at
    20 s, so that the record holds 360 clusters there (the estimate's own spread is then ≈ 4 %)."""
    errors = ImuErrors(gyroscope_noise_density=2.4e-4, gyroscope_random_walk=2e-4,
                       accelerometer_noise_density=1.7e-3, accelerometer_random_walk=1.5e-3)
    rate, seconds = 200.0, 7200.0
    n = int(rate * seconds)
    parameters = errors.parameters(rate)
    generator = np.random.default_rng(7)
    readings, bias, out = np.empty((n, 6)), np.zeros(6), np.empty(6)
    zero = np.zeros(3)
    draws = generator.standard_normal((n, IMU_DRAWS))
    for k in range(n):
        imu_sample(zero, zero, bias, draws[k], parameters, out)
        readings[k] = out
    clusters = np.array([10, 4000])  # τ = 0.05 s and 20 s
    taus = clusters / rate
    for column, (density, walk) in ((0, (2.4e-4, 2e-4)), (4, (1.7e-3, 1.5e-3))):
        measured = overlapping_allan_deviation(readings[:, column], rate, clusters)
        expected = np.hypot(density / np.sqrt(taus), walk * np.sqrt(taus / 3.0))
        assert measured == pytest.approx(expected, rel=0.10), (column, measured, expected)
        # and the regimes are the ones named: white noise at the short τ, the random walk at the long one
        assert density / math.sqrt(taus[0]) > 10 * walk * math.sqrt(taus[0] / 3.0)
        assert walk * math.sqrt(taus[1] / 3.0) > 3 * density / math.sqrt(taus[1])


def test_the_deterministic_errors_by_hand() -> None:
    """Scale factor, misalignment, turn-on bias, clipping and resolution, without noise: each against its
    definition, and no error at all when none is configured."""
    rates, force, out = np.array([0.3, -0.2, 1.0]), np.array([0.5, 0.1, 9.81]), np.empty(6)
    exact = ImuErrors()
    imu_sample(rates, force, np.zeros(6), np.zeros(IMU_DRAWS), exact.parameters(400.0), out)
    np.testing.assert_array_equal(out, np.concatenate([rates, force]))
    errors = ImuErrors(scale_factor=(0.01, 0.0, -0.02, 0.0, 0.03, 0.0), misalignment=(0.0, 0.0, 0.01, 0.0, 0.0, 0.0),
                       gyroscope_range=0.9, accelerometer_resolution=0.05)
    bias = np.array([0.01, 0.0, 0.0, 0.0, 0.0, -0.2])
    imu_sample(rates, force, bias, np.zeros(IMU_DRAWS), errors.parameters(400.0), out)
    skew = np.array([[0.0, -0.01, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.0]])  # a 0.01 rad turn about z
    gyro = np.diag([1.01, 1.0, 0.98]) @ (np.eye(3) + skew) @ rates + bias[:3]
    gyro = np.clip(gyro, -0.9, 0.9)
    accel = np.diag([1.0, 1.03, 1.0]) @ force + bias[3:]
    accel = 0.05 * np.floor(accel / 0.05 + 0.5)
    np.testing.assert_allclose(out, np.concatenate([gyro, accel]), rtol=0, atol=1e-12)
    assert out[2] == 0.9  # the z rate (0.98 + the misalignment's share) clipped


@pytest.mark.parametrize("changes, words", [
    ({"gyroscope_noise_density": -1.0}, "gyroscope_noise_density: must be a finite number ≥ 0"),
    ({"accelerometer_random_walk": math.nan}, "accelerometer_random_walk: must be a finite number ≥ 0"),
    ({"gyroscope_range": 0.0}, "gyroscope_range: must be > 0"),
    ({"turn_on_bias": (0.0,) * 5}, "turn_on_bias: must be 6 finite numbers"),
])
def test_bad_errors_are_refused_naming_the_key(changes: dict, words: str) -> None:
    with pytest.raises(ValueError, match=words):
        ImuErrors(**changes)
    with pytest.raises(ValueError, match="update_rate"):
        ImuErrors().parameters(0.0)
