"""An error-state extended Kalman filter on a quaternion (Solà, "Quaternion kinematics for the error-state Kalman
filter", 2017, §5 and §6), the IMU as its input: PX4's EKF2 at a smaller scale.

Nominal state (16): position p (m, world), velocity v (m/s, world), attitude q (body to world), gyroscope bias b_g
(rad/s) and accelerometer bias b_a (m/s²), both in the body frame. Error state (15): δp, δv, δθ (rad, a rotation in
the body frame: q_true = q ⊗ Exp(δθ)), δb_g, δb_a, with covariance P (15×15).

Propagation with the bias-corrected body rate ω and specific force f at the centre of mass (Solà eq. 260, 269):

    q ← q ⊗ Exp(ω̄ Δt)  (ω̄ the mean of this and the last sample's ω),   v ← v + (R f + g) Δt,
    p ← p + (v_old + v) Δt / 2,

with R the rotation after the attitude step: the onboard accelerometer reports the mean specific force over its
sample interval in the frame at the interval's end, so this is exact for an exact attitude (hexarotor.sensing).
The covariance is propagated every `covariance_period` s (PX4's EKF2 runs its at 100 Hz on accumulated IMU data)
with F = I + A Δt and Q from the IMU's noise densities (Solà eq. 270, 271):

    δp' = δv,  δv' = −R [f]× δθ − R δb_a + noise,  δθ' = −[ω]× δθ − δb_g + noise,  δb' = noise.

Measurements are fused one scalar at a time (exact for independent components): innovation y with Jacobian row H
(15) and variance σ²; S = H P Hᵀ + σ², K = P Hᵀ / S, δx ← δx + K (y − H δx), P ← P − K S Kᵀ; then δx is added to
the nominal state and reset to zero (the reset Jacobian is taken as the identity, Solà §6.3).
"""

import math

import numpy as np
from numba import njit

from hexarotor.estimation.quaternion import rotate_by_vector, rotation_of_quaternion
from hexarotor.vehicle.properties import GRAVITY

#: Error-state size.
ERROR_SIZE = 15
# The filter's row: nominal state, error state, P, scratch (F, F·P, H, P·Hᵀ, 24 more), its tuning, its memory.
E_POSITION, E_VELOCITY, E_QUATERNION, E_GYRO_BIAS, E_ACCEL_BIAS = 0, 3, 6, 10, 13
E_ERROR = 16
E_COVARIANCE = E_ERROR + ERROR_SIZE
E_F = E_COVARIANCE + ERROR_SIZE * ERROR_SIZE
E_FP = E_F + ERROR_SIZE * ERROR_SIZE
E_H = E_FP + ERROR_SIZE * ERROR_SIZE
E_PHT = E_H + ERROR_SIZE
E_SCRATCH = E_PHT + ERROR_SIZE
SCRATCH_SIZE = 24
# Tuning: continuous noise powers of the gyro (rad²/s), the accelerometer (m²/s³), the gyro and accelerometer bias
# walks (rad²/s³, m²/s⁵); the covariance period (s).
E_TUNING = E_SCRATCH + SCRATCH_SIZE
E_GYRO_NOISE, E_ACCEL_NOISE, E_GYRO_WALK, E_ACCEL_WALK, E_COVARIANCE_PERIOD = (E_TUNING + i for i in range(5))
# Memory: time since the covariance was last propagated (s), the last bias-corrected ω and f (body), whether a
# sample was propagated yet (0/1).
E_ELAPSED = E_COVARIANCE_PERIOD + 1
E_OMEGA = E_ELAPSED + 1
E_FORCE = E_OMEGA + 3
E_PROPAGATED = E_FORCE + 3
E_CHANGED = E_PROPAGATED + 1  # 1 once P changed since a reader last cleared it (its 1σ need not be recomputed)
#: Floats of the filter's row.
EKF_SIZE = E_CHANGED + 1

# The error state's blocks.
DP, DV, DTHETA, DBG, DBA = 0, 3, 6, 9, 12


def ekf_row(initial_std: np.ndarray, noise: tuple[float, float, float, float], covariance_period: float) -> np.ndarray:
    """A filter's row before its start: P = diag(initial_std²) (15: δp, δv, δθ, δb_g, δb_a, SI units), the IMU's
    noise densities (gyro rad/s/√Hz, accel m/s²/√Hz, gyro walk rad/s²/√Hz, accel walk m/s³/√Hz) and the covariance
    period (s). The nominal state is written at the first control step (`ekf_start`)."""
    row = np.zeros(EKF_SIZE)
    row[E_QUATERNION] = 1.0
    std = np.asarray(initial_std, dtype=np.float64)
    row[E_COVARIANCE:E_COVARIANCE + ERROR_SIZE ** 2] = np.diag(std ** 2).ravel()
    for offset, density in zip((E_GYRO_NOISE, E_ACCEL_NOISE, E_GYRO_WALK, E_ACCEL_WALK), noise, strict=True):
        row[offset] = density ** 2
    row[E_COVARIANCE_PERIOD] = covariance_period
    row[E_CHANGED] = 1.0
    return row


@njit(cache=True, _nrt=False)
def ekf_predict(e: np.ndarray, omega: np.ndarray, force: np.ndarray, dt: float) -> None:
    """Propagate the nominal state over dt (s) with the bias-corrected body rate `omega` (rad/s) and specific force
    `force` (m/s², at the centre of mass), both body frame; the covariance when its period has passed."""
    first = e[E_PROPAGATED] == 0.0
    scratch = e[E_SCRATCH:E_SCRATCH + SCRATCH_SIZE]
    wx, wy, wz = omega[0], omega[1], omega[2]
    if not first:
        wx, wy, wz = 0.5 * (wx + e[E_OMEGA]), 0.5 * (wy + e[E_OMEGA + 1]), 0.5 * (wz + e[E_OMEGA + 2])
    rotate_by_vector(e[E_QUATERNION:E_QUATERNION + 4], wx * dt, wy * dt, wz * dt, scratch[0:8])
    rotation = scratch[8:17]
    rotation_of_quaternion(e[E_QUATERNION:E_QUATERNION + 4], rotation)
    for i in range(3):
        acceleration = (rotation[3 * i] * force[0] + rotation[3 * i + 1] * force[1]
                        + rotation[3 * i + 2] * force[2]) - (GRAVITY if i == 2 else 0.0)
        old = e[E_VELOCITY + i]
        e[E_VELOCITY + i] = old + acceleration * dt
        e[E_POSITION + i] += 0.5 * (old + e[E_VELOCITY + i]) * dt
    for i in range(3):
        e[E_OMEGA + i] = omega[i]
        e[E_FORCE + i] = force[i]
    e[E_PROPAGATED] = 1.0
    e[E_ELAPSED] += dt
    if e[E_ELAPSED] >= e[E_COVARIANCE_PERIOD] - 1e-12:
        ekf_propagate_covariance(e)


@njit(cache=True, _nrt=False)
def ekf_propagate_covariance(e: np.ndarray) -> None:
    """P ← F P Fᵀ + Q over the time since the last propagation, with the last ω, f and the current attitude."""
    dt = e[E_ELAPSED]
    if dt <= 0.0:
        return
    e[E_ELAPSED] = 0.0
    e[E_CHANGED] = 1.0
    n = ERROR_SIZE
    f = e[E_F:E_F + n * n]
    rotation = e[E_SCRATCH:E_SCRATCH + 9]
    rotation_of_quaternion(e[E_QUATERNION:E_QUATERNION + 4], rotation)
    for i in range(n * n):
        f[i] = 0.0
    for i in range(n):
        f[n * i + i] = 1.0
    fx, fy, fz = e[E_FORCE], e[E_FORCE + 1], e[E_FORCE + 2]
    wx, wy, wz = e[E_OMEGA], e[E_OMEGA + 1], e[E_OMEGA + 2]
    for i in range(3):
        f[n * (DP + i) + DV + i] = dt
        f[n * (DTHETA + i) + DBG + i] = -dt
        r0, r1, r2 = rotation[3 * i], rotation[3 * i + 1], rotation[3 * i + 2]
        # −R [f]× (row i): [f]× = [[0, −fz, fy], [fz, 0, −fx], [−fy, fx, 0]]
        f[n * (DV + i) + DTHETA] = -dt * (r1 * fz - r2 * fy)
        f[n * (DV + i) + DTHETA + 1] = -dt * (-r0 * fz + r2 * fx)
        f[n * (DV + i) + DTHETA + 2] = -dt * (r0 * fy - r1 * fx)
        for j in range(3):
            f[n * (DV + i) + DBA + j] = -dt * rotation[3 * i + j]
    # I − [ω]× dt
    f[n * (DTHETA + 0) + DTHETA + 1] = wz * dt
    f[n * (DTHETA + 0) + DTHETA + 2] = -wy * dt
    f[n * (DTHETA + 1) + DTHETA + 0] = -wz * dt
    f[n * (DTHETA + 1) + DTHETA + 2] = wx * dt
    f[n * (DTHETA + 2) + DTHETA + 0] = wy * dt
    f[n * (DTHETA + 2) + DTHETA + 1] = -wx * dt
    p = e[E_COVARIANCE:E_COVARIANCE + n * n]
    fp = e[E_FP:E_FP + n * n]
    for i in range(n):  # F P (F is sparse: skip its zeros)
        for j in range(n):
            fp[n * i + j] = 0.0
        for k in range(n):
            a = f[n * i + k]
            if a != 0.0:
                for j in range(n):
                    fp[n * i + j] += a * p[n * k + j]
    for i in range(n):  # (F P) Fᵀ, symmetric: the upper triangle, mirrored
        for j in range(i, n):
            acc = 0.0
            for k in range(n):
                b = f[n * j + k]
                if b != 0.0:
                    acc += fp[n * i + k] * b
            p[n * i + j] = acc
            p[n * j + i] = acc
    for i in range(3):
        p[n * (DV + i) + DV + i] += e[E_ACCEL_NOISE] * dt
        p[n * (DTHETA + i) + DTHETA + i] += e[E_GYRO_NOISE] * dt
        p[n * (DBG + i) + DBG + i] += e[E_GYRO_WALK] * dt
        p[n * (DBA + i) + DBA + i] += e[E_ACCEL_WALK] * dt


@njit(cache=True, _nrt=False)
def ekf_clear_row(e: np.ndarray) -> None:
    """H ← 0, for the next scalar measurement's Jacobian row."""
    for i in range(ERROR_SIZE):
        e[E_H + i] = 0.0


@njit(cache=True, _nrt=False)
def ekf_fuse(e: np.ndarray, innovation: float, variance: float) -> float:
    """Fuse one scalar measurement: its innovation against the nominal state, H in the row's H section, its
    variance σ². Returns the innovation's variance S (the covariance is brought to now first)."""
    if e[E_ELAPSED] > 0.0:
        ekf_propagate_covariance(e)
    n = ERROR_SIZE
    h = e[E_H:E_H + n]
    p = e[E_COVARIANCE:E_COVARIANCE + n * n]
    pht = e[E_PHT:E_PHT + n]
    corrected = innovation
    s = variance
    for i in range(n):
        acc = 0.0
        for j in range(n):
            if h[j] != 0.0:
                acc += p[n * i + j] * h[j]
        pht[i] = acc
        s += h[i] * acc
        corrected -= h[i] * e[E_ERROR + i]
    if not s > 0.0:
        return s
    e[E_CHANGED] = 1.0
    for i in range(n):
        e[E_ERROR + i] += pht[i] * corrected / s
    for i in range(n):
        for j in range(n):
            p[n * i + j] -= pht[i] * pht[j] / s
    return s


@njit(cache=True, _nrt=False)
def ekf_fuse_component(e: np.ndarray, index: int, innovation: float, variance: float) -> float:
    """`ekf_fuse` for a measurement of one error-state component (H = the unit row of `index`): the same update
    without the products with H's zeros."""
    if e[E_ELAPSED] > 0.0:
        ekf_propagate_covariance(e)
    n = ERROR_SIZE
    p = e[E_COVARIANCE:E_COVARIANCE + n * n]
    pht = e[E_PHT:E_PHT + n]
    for i in range(n):
        pht[i] = p[n * i + index]
    s = pht[index] + variance
    if not s > 0.0:
        return s
    e[E_CHANGED] = 1.0
    gain = (innovation - e[E_ERROR + index]) / s
    for i in range(n):
        e[E_ERROR + i] += pht[i] * gain
    for i in range(n):
        a = pht[i] / s
        for j in range(n):
            p[n * i + j] -= a * pht[j]
    return s


@njit(cache=True, _nrt=False)
def ekf_inject(e: np.ndarray) -> None:
    """Add the error state to the nominal state and reset it to zero."""
    for i in range(3):
        e[E_POSITION + i] += e[E_ERROR + DP + i]
        e[E_VELOCITY + i] += e[E_ERROR + DV + i]
        e[E_GYRO_BIAS + i] += e[E_ERROR + DBG + i]
        e[E_ACCEL_BIAS + i] += e[E_ERROR + DBA + i]
    rotate_by_vector(e[E_QUATERNION:E_QUATERNION + 4], e[E_ERROR + DTHETA], e[E_ERROR + DTHETA + 1],
                     e[E_ERROR + DTHETA + 2], e[E_SCRATCH:E_SCRATCH + 8])
    for i in range(ERROR_SIZE):
        e[E_ERROR + i] = 0.0


@njit(cache=True, _nrt=False)
def ekf_std(e: np.ndarray, index: int) -> float:
    """1σ of error-state component `index` (0…14)."""
    return math.sqrt(max(e[E_COVARIANCE + ERROR_SIZE * index + index], 0.0))
