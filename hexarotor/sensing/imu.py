"""What an inertial measurement unit measures, and how its errors are drawn (issue 32, first part: the
measurement and its noise as functions; the sensor stage that samples them at the IMU's rate comes next).

Frames: world z up, body x forward, y left, z up (FLU), the IMU frame turned from the body frame by
`orientation_deg` (roll, pitch, yaw, ZYX as the rest of the testbed). The gyroscope measures the body's angular
velocity, the accelerometer the specific force at the IMU's position r (body frame, from the centre of mass):

    f = Rᵀ (a − g) + α × r + ω × (ω × r)

with R the body-to-world rotation, a the centre of mass's acceleration (world), g = (0, 0, −9.81) m/s², ω and α
= ω̇ the body rates and angular acceleration (body frame). In free fall it reads 0; standing level, +9.81 up.

Noise in Kalibr's convention (`imu.yaml`): a white noise of density N (gyroscope rad/s/√Hz, accelerometer
m/s²/√Hz) gives samples at the update rate f with σ = N √f; a bias random walk of density K (rad/s²/√Hz, m/s³/√Hz)
moves the bias by K / √f · w at each sample (w standard normal). Their Allan deviations: N / √τ and K √(τ / 3).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hexarotor.controllers.kinematics import rotation_from_euler
from hexarotor.vehicle.properties import GRAVITY

#: Standard-normal draws per IMU sample: white noise (3 gyro, 3 accel) and bias steps (3 gyro, 3 accel).
IMU_DRAWS = 12


def imu_rotation(orientation_deg: tuple[float, float, float]) -> np.ndarray:
    """R (3×3) from the IMU frame to the body frame, of its ZYX Euler angles (deg: roll, pitch, yaw)."""
    out = np.empty((3, 3))
    rotation_from_euler(np.radians(np.asarray(orientation_deg, dtype=float)), out)
    return out


def specific_force(rotation: np.ndarray, acceleration: np.ndarray, rates: np.ndarray, angular_acceleration: np.ndarray,
                   position: np.ndarray) -> np.ndarray:
    """The specific force (m/s², body frame) at `position` (m, body frame, from the centre of mass) of a body with
    body-to-world `rotation`, centre-of-mass `acceleration` (m/s², world), body `rates` (rad/s) and
    `angular_acceleration` (rad/s², body frame)."""
    gravity = np.array([0.0, 0.0, -GRAVITY])
    return (rotation.T @ (np.asarray(acceleration) - gravity) + np.cross(angular_acceleration, position)
            + np.cross(rates, np.cross(rates, position)))


@dataclass(frozen=True)
class ImuErrors:
    """An IMU's error model: Kalibr's noise densities and random walks, the bias it starts with (turn-on bias,
    gyro rad/s then accel m/s², IMU frame), scale factors (fractions: 0.01 reads 1 % high), misalignment (rad: the
    small rotation of the sensing axes from the IMU frame), range (|reading| clipped at it; inf: none) and
    resolution (the reading rounded to a multiple of it; 0: none), gyroscope then accelerometer."""

    gyroscope_noise_density: float = 0.0       # rad/s/√Hz
    gyroscope_random_walk: float = 0.0         # rad/s²/√Hz
    accelerometer_noise_density: float = 0.0   # m/s²/√Hz
    accelerometer_random_walk: float = 0.0     # m/s³/√Hz
    turn_on_bias: tuple[float, ...] = (0.0,) * 6
    scale_factor: tuple[float, ...] = (0.0,) * 6
    misalignment: tuple[float, ...] = (0.0,) * 6
    gyroscope_range: float = math.inf          # rad/s
    accelerometer_range: float = math.inf      # m/s²
    gyroscope_resolution: float = 0.0          # rad/s
    accelerometer_resolution: float = 0.0      # m/s²

    def __post_init__(self) -> None:
        for name in ("gyroscope_noise_density", "gyroscope_random_walk", "accelerometer_noise_density",
                     "accelerometer_random_walk", "gyroscope_resolution", "accelerometer_resolution"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number ≥ 0, got {value!r}")
        for name in ("gyroscope_range", "accelerometer_range"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}: must be > 0 (inf: no clipping), got {getattr(self, name)!r}")
        for name in ("turn_on_bias", "scale_factor", "misalignment"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.shape != (6,) or not np.all(np.isfinite(values)):
                raise ValueError(f"{name}: must be 6 finite numbers (gyroscope x y z, accelerometer x y z)")

    def parameters(self, update_rate: float) -> np.ndarray:
        """The row `imu_sample` reads, for samples at `update_rate` (Hz): σ of the white noise (2), σ of a bias step
        (2), the two 3×3 sensing matrices (I + scale)(I + [misalignment]×), ranges (2), resolutions (2)."""
        if not (math.isfinite(update_rate) and update_rate > 0.0):
            raise ValueError(f"update_rate: must be a finite number > 0 Hz, got {update_rate!r}")
        root = math.sqrt(update_rate)
        matrices = []
        for k in (0, 3):
            scale = np.diag(1.0 + np.asarray(self.scale_factor[k:k + 3], dtype=float))
            x, y, z = self.misalignment[k:k + 3]
            matrices.append(scale @ (np.eye(3) + np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])))
        return np.concatenate([[self.gyroscope_noise_density * root, self.accelerometer_noise_density * root,
                                self.gyroscope_random_walk / root, self.accelerometer_random_walk / root],
                               matrices[0].ravel(), matrices[1].ravel(),
                               [self.gyroscope_range, self.accelerometer_range,
                                self.gyroscope_resolution, self.accelerometer_resolution]])


@njit(cache=True, _nrt=False)
def imu_sample(rates: np.ndarray, force: np.ndarray, bias: np.ndarray, draws: np.ndarray, p: np.ndarray,
               out: np.ndarray) -> None:
    """One IMU sample: the true body `rates` (rad/s) and specific `force` (m/s²), both in the IMU frame, through
    the sensing matrices, plus the bias (6, updated in place by one random-walk step after it is read) and white
    noise, clipped to the range and rounded to the resolution; `draws` 12 standard normals (IMU_DRAWS), `p` the
    row of ImuErrors.parameters. out: gyroscope (3) then accelerometer (3)."""
    for s in range(2):
        true = rates if s == 0 else force
        matrix = 4 + 9 * s
        for i in range(3):
            value = 0.0
            for j in range(3):
                value += p[matrix + 3 * i + j] * true[j]
            value += bias[3 * s + i] + p[s] * draws[3 * s + i]
            limit = p[22 + s]
            if value > limit:
                value = limit
            elif value < -limit:
                value = -limit
            step = p[24 + s]
            if step > 0.0:
                value = step * math.floor(value / step + 0.5)
            out[3 * s + i] = value
            bias[3 * s + i] += p[2 + s] * draws[6 + 3 * s + i]
