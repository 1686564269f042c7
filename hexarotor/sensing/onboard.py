"""The onboard sensor suite (`[sensors] type = "onboard"`): an IMU, GNSS, motion capture, a barometer, a
magnetometer and ESC telemetry, each at its own rate with its own latency, and the estimator that turns their
readings into the state the controllers fly on (`[estimator]`: "truth" hands them the true state, "ekf" the
error-state Kalman filter's estimate, hexarotor.estimation.ekf).

Each sensor samples at the control steps where its schedule falls: a sample at step k when ⌊k f Δt⌋ moved on (f its
update rate, Δt the control period; a rate that does not divide the control rate keeps its mean, its samples on the
control grid), and its reading is released `latency` later (rounded to whole control steps). Its draws are the
vehicle's standard normals of that step (same scenario and seed, same readings, whatever the batch).

- IMU (hexarotor.sensing.imu): the gyroscope reads the body rate now, the accelerometer the mean specific force at
  the IMU since its last sample (the velocity change over the interval, as an IMU's delta-velocity output, plus the
  lever-arm terms ᾱ × r + ω × (ω × r)), in the frame at the interval's end; both in the IMU frame.
- GNSS: position (with a random walk) and velocity, world frame. Motion capture: position and attitude (a small
  rotation of σ per axis), with dropouts. Barometer: altitude with a drifting offset. Magnetometer: the world field
  in the body frame. ESC telemetry: each rotor's speed (rotor-speed motors), rounded to its resolution.

The readings go to the log (NaN where a sensor released nothing in that step), see `OnboardSensors.log_columns`.
"""

import math
from dataclasses import dataclass, field
from functools import cached_property
from statistics import NormalDist

import numpy as np
from numba import njit

from hexarotor.controllers.kernel import KernelSpec, RowLayout, due, section
from hexarotor.estimation.ekf import (
    DBA,
    DBG,
    DP,
    DTHETA,
    DV,
    E_ACCEL_BIAS,
    E_CHANGED,
    E_ERROR,
    E_FORCE,
    E_GYRO_BIAS,
    E_H,
    E_OMEGA,
    E_POSITION,
    E_PROPAGATED,
    E_QUATERNION,
    E_VELOCITY,
    ekf_clear_row,
    ekf_fuse,
    ekf_fuse_component,
    ekf_inject,
    ekf_predict,
    ekf_row,
    ekf_std,
)
from hexarotor.estimation.quaternion import (
    quaternion_of_euler,
    rotate_by_vector,
    rotation_of_quaternion,
    rotation_vector_between,
)
from hexarotor.physics.rotors import (
    F_IMBALANCE,
    FEEDBACK_ESC,
    FEEDBACK_NONE,
    MOTOR_FAULTS,
    P_KIND,
    P_SPIN,
    SPEED,
    faults_at,
    geometry_at,
    state_at,
)
from hexarotor.physics.state import euler_from_quaternion
from hexarotor.sensing.faults import FAULTY_SENSORS, SensorFault
from hexarotor.sensing.faults import MODES as FAULT_MODES
from hexarotor.sensing.imu import IMU_DRAWS, ImuErrors, imu_rotation, imu_sample
from hexarotor.vehicle.properties import GRAVITY

#: The sensors of a suite, in the row's (and the log's) order.
SENSORS = ("imu", "gnss", "mocap", "barometer", "magnetometer", "esc")
IMU, GNSS, MOCAP, BAROMETER, MAGNETOMETER, ESC = range(6)
#: Readings per sample (the log's columns; ESC: one per rotor, -1) and values a ring slot keeps (mocap: the
#: attitude as a quaternion).
READING_WIDTH = (6, 6, 6, 1, 3, -1)
RING_WIDTH = (6, 6, 7, 1, 3, -1)
#: Standard normals a sample draws (ESC: one per rotor).
SENSOR_DRAWS = (IMU_DRAWS, 9, 7, 2, 3, -1)
#: Most control steps a reading may be held back.
MAX_LATENCY_STEPS = 1000

# A sensor's section: its schedule (rate increment f Δt, latency steps, ring slots, first draw, log offset, last
# sample step), its own parameters and state from D_OWN, then its ring (slots × (1 + ring width): a fresh flag,
# then the values).
D_INCREMENT, D_LATENCY, D_SLOTS, D_DRAWS, D_LOG, D_LAST = range(6)
D_OWN = 6
# IMU: the error model's row (26), position r (3, body), R_bi (9), then the last sample's velocity (3, world) and
# body rates (3), whether there was one, the bias (6), the last released sample's step, then the vibration's terms.
I_ERRORS, I_POSITION, I_ROTATION = D_OWN, D_OWN + 26, D_OWN + 29
I_VELOCITY, I_RATES, I_HAS_LAST, I_BIAS, I_RELEASED = D_OWN + 38, D_OWN + 41, D_OWN + 44, D_OWN + 45, D_OWN + 51
# Then the vehicle's mass (kg), each rotor's imbalance (N, kg·m) and angle (N, rad): the vibration.
I_MASS, I_IMBALANCE = D_OWN + 52, D_OWN + 53
I_SIZE = D_OWN + 53  # (+ 2N)
# GNSS: σ position (3), σ velocity (3), random walk (m/√s), the walk's offset (3).
G_POSITION_STD, G_VELOCITY_STD, G_WALK, G_OFFSET = D_OWN, D_OWN + 3, D_OWN + 6, D_OWN + 7
G_SIZE = D_OWN + 10
# Motion capture: σ position, σ attitude (rad), the draw below which a sample drops out.
M_POSITION_STD, M_ATTITUDE_STD, M_DROPOUT = D_OWN, D_OWN + 1, D_OWN + 2
M_SIZE = D_OWN + 3
# Barometer: σ, the drift's walk (m/√s), the drift.
B_STD, B_WALK, B_DRIFT = D_OWN, D_OWN + 1, D_OWN + 2
B_SIZE = D_OWN + 3
# Magnetometer: σ (per axis, gauss), the world field (3, gauss).
MAG_STD, MAG_FIELD = D_OWN, D_OWN + 1
MAG_SIZE = D_OWN + 4
# ESC telemetry: σ (rad/s), resolution (rad/s).
ESC_STD, ESC_RESOLUTION = D_OWN, D_OWN + 1
ESC_SIZE = D_OWN + 2
OWN_SIZE = (I_SIZE, G_SIZE, M_SIZE, B_SIZE, MAG_SIZE, ESC_SIZE)

# The header: the step counter, the control period, the estimator (0 truth, 1 ekf), its initialisation (0 from
# the measurements, 1 exact), whether it started, its history's slots, the rotor count N, a sensor fault's floats.
H_COUNTER, H_PERIOD, H_ESTIMATOR, H_EXACT, H_STARTED, H_HISTORY_SLOTS, H_ROTORS, H_FAULT_WIDTH = range(8)
H_SIZE = 8
# Row sections (hexarotor.controllers.kernel.RowLayout), in this order.
ROW = RowLayout.of("header", *SENSORS, "log", "ekf", "history", "scratch", "faults")
S_HEADER, S_LOG, S_EKF, S_HISTORY, S_SCRATCH, S_FAULTS = 0, 7, 8, 9, 10, 11
# A sensor fault (hexarotor.sensing.faults): the suite's sensor, the first value it changes and how many, its mode
# (MODES' order), axis (−1: all), value, start, end (s), its first draw (−1: none), whether it began, then the
# values it holds (stuck).
Q_SENSOR, Q_FIRST, Q_WIDTH, Q_MODE, Q_AXIS, Q_VALUE, Q_START, Q_END, Q_DRAWS, Q_BEGAN, Q_HELD = range(11)
SCRATCH_SIZE = 64
#: A history slot: the filter's position, velocity and attitude quaternion at one control step (10), then the
#: sums of the corrections made until then (9: δp, δv, δθ). The history section starts with the sums until now, so
#: that a slot is brought up to date by the corrections made since it was written in O(1) (`_at_measurement`).
HISTORY_STATE = 10
HISTORY_WIDTH = HISTORY_STATE + 9
CORRECTIONS = 9
#: The estimate's log columns (ekf only).
ESTIMATE_COLUMNS = (
    *(f"estimate_{a}" for a in ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")),
    *(f"estimate_std_{a}" for a in ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")),
    *(f"estimate_gyroscope_bias_{a}" for a in "xyz"), *(f"estimate_accelerometer_bias_{a}" for a in "xyz"),
    *(f"estimate_std_gyroscope_bias_{a}" for a in "xyz"), *(f"estimate_std_accelerometer_bias_{a}" for a in "xyz"),
)
#: Floors of the variances the filter assumes (a noise-free sensor still gets a finite weight).
POSITION_VARIANCE_FLOOR, VELOCITY_VARIANCE_FLOOR, ANGLE_VARIANCE_FLOOR = 1e-12, 1e-12, 1e-12
MAGNETIC_VARIANCE_FLOOR = 1e-12
DENSITY_FLOOR = 1e-9
_E_H = E_H


@dataclass(frozen=True)
class ImuSensor:
    """An IMU at `position` (m, body frame, from the centre of mass) turned by `orientation_deg` from the body
    frame, with its error model, sampled at `update_rate` (Hz), its readings `latency` (s) old. Each rotor's
    imbalance u (kg·m) shakes it: a force u ω² turning with the rotor in its plane, over the vehicle's mass."""

    errors: ImuErrors = field(default_factory=ImuErrors)
    update_rate: float = 1000.0
    latency: float = 0.0
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Each rotor's mass imbalance (kg·m; one value for all, or one per rotor): the vibration it sees.
    rotor_imbalance: float | tuple[float, ...] = 0.0


@dataclass(frozen=True)
class GnssSensor:
    """Position (world, m; σ per axis, plus a random walk of `position_random_walk` m/√s) and velocity (m/s)."""

    update_rate: float = 10.0
    latency: float = 0.1
    position_noise_std: tuple[float, float, float] = (0.3, 0.3, 0.5)
    velocity_noise_std: tuple[float, float, float] = (0.05, 0.05, 0.1)
    position_random_walk: float = 0.01


@dataclass(frozen=True)
class MocapSensor:
    """Position (world, m) and attitude (a rotation of σ rad per body axis), a sample lost with
    `dropout_probability`."""

    update_rate: float = 200.0
    latency: float = 0.005
    position_noise_std: float = 0.0005
    attitude_noise_std: float = math.radians(0.1)
    dropout_probability: float = 0.0


@dataclass(frozen=True)
class BarometerSensor:
    """Altitude (m, world z) with white noise and an offset drifting as a random walk (m/√s)."""

    update_rate: float = 50.0
    latency: float = 0.0
    noise_std: float = 0.1
    drift_random_walk: float = 0.005


@dataclass(frozen=True)
class MagnetometerSensor:
    """The world magnetic field `field` (gauss) in the body frame, with white noise (gauss per axis)."""

    update_rate: float = 50.0
    latency: float = 0.0
    noise_std: float = 0.005
    field: tuple[float, float, float] = (0.21, 0.0, -0.42)


@dataclass(frozen=True)
class EscTelemetry:
    """Each rotor's speed (rad/s) as its ESC reports it: white noise, rounded to `resolution` (0: none)."""

    update_rate: float = 500.0
    latency: float = 0.0
    noise_std: float = 2.0
    resolution: float = 0.0


@dataclass(frozen=True)
class Estimator:
    """`kind` "truth" (the controllers get the true state) or "ekf" (the filter's estimate). The filter starts
    at the first control step: "measured" takes roll and pitch from the first accelerometer sample (the vehicle
    taken as unaccelerated), position, velocity and yaw from the launch point (the scenario's initial state), with
    the 1σ given; "exact" takes the true state and biases. Its covariance is propagated at `covariance_rate` Hz
    (PX4's EKF2: 100 Hz)."""

    kind: str = "truth"
    initial: str = "measured"
    covariance_rate: float = 100.0
    initial_position_std: float = 0.5
    initial_velocity_std: float = 0.5
    initial_attitude_std: tuple[float, float, float] = (math.radians(2.0), math.radians(2.0), math.radians(10.0))
    initial_gyroscope_bias_std: float = 0.02
    initial_accelerometer_bias_std: float = 0.2


@dataclass(frozen=True)
class OnboardSensors:
    """An onboard sensor suite (each sensor None when absent) and its estimator, for a vehicle of `rotors` rotors
    flown at `control_period` s."""

    control_period: float
    rotors: int
    imu: ImuSensor | None = None
    #: The vehicle's mass (kg), for the vibration's acceleration.
    mass: float = 1.0
    gnss: GnssSensor | None = None
    mocap: MocapSensor | None = None
    barometer: BarometerSensor | None = None
    magnetometer: MagnetometerSensor | None = None
    esc: EscTelemetry | None = None
    estimator: Estimator = field(default_factory=Estimator)
    #: Sensor faults (hexarotor.sensing.faults).
    faults: tuple[SensorFault, ...] = ()
    name = "onboard"

    def events(self) -> list[tuple[float, str, str]]:
        """(time_s, kind, message) of every sensor fault's start and end, in time order."""
        events = []
        for fault in self.faults:
            events.append((fault.start, "fault_start", fault.describe()))
            if math.isfinite(fault.end):
                events.append((fault.end, "fault_recovery", f"sensor {fault.sensor}: back to normal"))
        return sorted(events, key=lambda e: e[0])

    def _fault_draws(self) -> int:
        return max(3, self.rotors)

    def _fault_width(self) -> int:
        return Q_HELD + max(3, self.rotors)

    def sensors(self) -> tuple:
        """The sensors in the row's order (None where absent)."""
        return (self.imu, self.gnss, self.mocap, self.barometer, self.magnetometer, self.esc)

    def _width(self, table: tuple[int, ...], index: int) -> int:
        return self.rotors if table[index] < 0 else table[index]

    @property
    def draws(self) -> int:
        """Standard normals per control step: those of every present sensor."""
        own = sum(self._width(SENSOR_DRAWS, i) for i, s in enumerate(self.sensors()) if s is not None)
        return own + self._fault_draws() * sum(1 for f in self.faults if f.mode == "noise")

    @property
    def log_columns(self) -> tuple[str, ...]:
        """The log's columns of the readings (and of the estimate, with the filter), in the row's order."""
        names = {
            IMU: [f"imu_gyro_{a}" for a in "xyz"] + [f"imu_accel_{a}" for a in "xyz"],
            GNSS: [f"gnss_{a}" for a in ("x", "y", "z", "vx", "vy", "vz")],
            MOCAP: [f"mocap_{a}" for a in ("x", "y", "z", "roll", "pitch", "yaw")],
            BAROMETER: ["barometer_altitude"],
            MAGNETOMETER: [f"magnetometer_{a}" for a in "xyz"],
            ESC: [f"rotor_speed_measured_{i + 1}" for i in range(self.rotors)],
        }
        columns = [c for i, s in enumerate(self.sensors()) if s is not None for c in names[i]]
        if self.estimator.kind == "ekf":
            columns += ESTIMATE_COLUMNS
        return tuple(columns)

    @cached_property
    def log_offset(self) -> int:
        """Where the log's columns start in the kernel's row (its row built once, not at every look)."""
        return int(self.kernel().parameters[S_LOG])

    def latency_steps(self, latency: float) -> int:
        """A latency (s) in whole control steps (rounded to the nearest)."""
        return round(latency / self.control_period)

    def _sensor_block(self, index: int, sensor, draws_at: int, log_at: int) -> np.ndarray:
        dt = self.control_period
        latency = self.latency_steps(sensor.latency)
        slots = latency + 1
        ring = self._width(RING_WIDTH, index) + 1
        extra = 2 * self.rotors if index == IMU else 0
        own = np.zeros(OWN_SIZE[index] + extra + slots * ring)
        own[D_INCREMENT], own[D_LATENCY], own[D_SLOTS] = sensor.update_rate * dt, latency, slots
        own[D_DRAWS], own[D_LOG], own[D_LAST] = draws_at, log_at, -1.0
        if index == IMU:
            own[I_ERRORS:I_ERRORS + 26] = sensor.errors.parameters(sensor.update_rate)
            own[I_POSITION:I_POSITION + 3] = sensor.position
            own[I_ROTATION:I_ROTATION + 9] = imu_rotation(sensor.orientation_deg).ravel()
            own[I_BIAS:I_BIAS + 6] = sensor.errors.turn_on_bias
            own[I_RELEASED] = -1.0
            own[I_MASS] = self.mass
            own[I_IMBALANCE:I_IMBALANCE + self.rotors] = np.broadcast_to(
                np.asarray(sensor.rotor_imbalance, dtype=float), (self.rotors,))
            # the rotors' angles at the start: the golden angle apart (no two in step, none cancelling another)
            own[I_IMBALANCE + self.rotors:I_IMBALANCE + 2 * self.rotors] = (
                np.arange(self.rotors) * math.pi * (3.0 - math.sqrt(5.0))) % (2.0 * math.pi)
        elif index == GNSS:
            own[G_POSITION_STD:G_POSITION_STD + 3] = sensor.position_noise_std
            own[G_VELOCITY_STD:G_VELOCITY_STD + 3] = sensor.velocity_noise_std
            own[G_WALK] = sensor.position_random_walk
        elif index == MOCAP:
            own[M_POSITION_STD], own[M_ATTITUDE_STD] = sensor.position_noise_std, sensor.attitude_noise_std
            probability = sensor.dropout_probability
            own[M_DROPOUT] = -math.inf if probability <= 0.0 else NormalDist().inv_cdf(min(probability, 1 - 1e-16))
        elif index == BAROMETER:
            own[B_STD], own[B_WALK] = sensor.noise_std, sensor.drift_random_walk
        elif index == MAGNETOMETER:
            own[MAG_STD] = sensor.noise_std
            own[MAG_FIELD:MAG_FIELD + 3] = sensor.field
        else:
            own[ESC_STD], own[ESC_RESOLUTION] = sensor.noise_std, sensor.resolution
        return own

    def kernel(self) -> KernelSpec:
        """The engine's kernel and its row (header, a section per sensor, the log's readings, the filter, its
        history, scratch)."""
        values: dict[str, np.ndarray] = {}
        draws_at = log_at = 0
        slots = 1
        for index, (name, sensor) in enumerate(zip(SENSORS, self.sensors(), strict=True)):
            if sensor is None:
                values[name] = np.zeros(0)
                continue
            values[name] = self._sensor_block(index, sensor, draws_at, log_at)
            draws_at += self._width(SENSOR_DRAWS, index)
            log_at += self._width(READING_WIDTH, index)
            if index in (GNSS, MOCAP, BAROMETER, MAGNETOMETER):
                slots = max(slots, self.latency_steps(sensor.latency) + 1)
        estimator = self.estimator
        ekf = estimator.kind == "ekf"
        header = np.zeros(H_SIZE)
        header[H_PERIOD] = self.control_period
        header[H_ESTIMATOR] = 1.0 if ekf else 0.0
        header[H_EXACT] = 1.0 if estimator.initial == "exact" else 0.0
        header[H_HISTORY_SLOTS] = slots
        header[H_ROTORS] = self.rotors
        values["header"] = header
        values["log"] = np.full(len(self.log_columns), math.nan)
        if ekf:
            imu = self.imu
            errors = imu.errors
            std = np.concatenate([[estimator.initial_position_std] * 3, [estimator.initial_velocity_std] * 3,
                                  estimator.initial_attitude_std, [estimator.initial_gyroscope_bias_std] * 3,
                                  [estimator.initial_accelerometer_bias_std] * 3])
            noise = tuple(max(d, DENSITY_FLOOR) for d in (
                errors.gyroscope_noise_density, errors.accelerometer_noise_density, errors.gyroscope_random_walk,
                errors.accelerometer_random_walk))
            values["ekf"] = ekf_row(std, noise, 1.0 / estimator.covariance_rate)
            values["history"] = np.zeros(CORRECTIONS + slots * HISTORY_WIDTH)
        else:
            values["ekf"], values["history"] = np.zeros(0), np.zeros(0)
        values["scratch"] = np.zeros(SCRATCH_SIZE)
        width = self._fault_width()
        header[H_FAULT_WIDTH] = width
        rows = np.zeros((len(self.faults), width))
        for row, fault in zip(rows, self.faults, strict=True):
            sensor, first, count = FAULTY_SENSORS[fault.sensor]
            row[Q_SENSOR], row[Q_FIRST] = SENSORS.index(sensor), first
            row[Q_WIDTH] = self.rotors if count < 0 else count
            row[Q_MODE], row[Q_AXIS], row[Q_VALUE] = FAULT_MODES.index(fault.mode), fault.axis, fault.value
            row[Q_START], row[Q_END], row[Q_DRAWS] = fault.start, fault.end, -1.0
            if fault.mode == "noise":
                row[Q_DRAWS] = draws_at
                draws_at += self._fault_draws()
        values["faults"] = rows.ravel()
        return KernelSpec(onboard_kernel, ROW.pack(values))


@njit(cache=True, _nrt=False)
def onboard_kernel(true_state: np.ndarray, draws: np.ndarray, p: np.ndarray, measured_out: np.ndarray,
                   rotor_row: np.ndarray, feedback_out: np.ndarray) -> None:
    """One control step of the suite: sample the due sensors, release the readings whose latency has passed (into
    the log section, NaN elsewhere), run the estimator, write the state the controllers see and the rotor-speed
    feedback the plug-ins that ask for it get (hexarotor.physics.rotors: the ESC telemetry's last reading, held,
    with its age; none without ESC telemetry)."""
    header = section(p, S_HEADER)
    log = section(p, S_LOG)
    scratch = section(p, S_SCRATCH)
    k = int(header[H_COUNTER])
    dt = header[H_PERIOD]
    readings = log.shape[0] - (len(ESTIMATE_COLUMNS) if header[H_ESTIMATOR] == 1.0 else 0)
    for i in range(readings):  # (the estimate's columns are written at every step)
        log[i] = math.nan
    rotation = scratch[0:9]
    quaternion = scratch[9:13]
    quaternion_of_euler(true_state[6], true_state[7], true_state[8], quaternion)
    rotation_of_quaternion(quaternion, rotation)
    released = scratch[13:19]  # 1 where sensor s released a reading in this step
    work = scratch[19:SCRATCH_SIZE]
    n = int(header[H_ROTORS])
    for s in range(6):
        released[s] = 0.0
        own = section(p, 1 + s)
        if own.shape[0] == 0:
            continue
        width = RING_WIDTH[s] if s != ESC else n
        slots = int(own[D_SLOTS])
        head = _ring_slot(own, k % slots, width)
        head[0] = 0.0
        if due(k, own[D_INCREMENT]):  # the sensor samples now
            d = draws[int(own[D_DRAWS]):]
            if _sample(s, own, k, dt, true_state, rotation, quaternion, d, rotor_row, head[1:], work, n):
                head[0] = 0.0 if _faulty(p, s, k * dt, head[1:], draws) else 1.0
            own[D_LAST] = k
        out = _ring_slot(own, (k + 1) % slots, width)  # written `latency` steps ago
        if out[0] == 1.0:
            released[s] = 1.0
            _log_reading(s, out[1:], log[int(own[D_LOG]):], work)
    _speed_feedback(section(p, 1 + ESC), n, k, dt, released[ESC] == 1.0, feedback_out)
    if header[H_ESTIMATOR] == 0.0:
        for i in range(12):
            measured_out[i] = true_state[i]
    else:
        _estimate(p, k, dt, true_state, quaternion, released, measured_out, work)
    header[H_COUNTER] = k + 1


@njit(cache=True, _nrt=False)
def _speed_feedback(own: np.ndarray, n: int, k: int, dt: float, released: bool, feedback: np.ndarray) -> None:
    """The rotor-speed feedback from the ESC telemetry (`own`, its section) at step k: the reading released now
    (sampled `latency` steps ago), else the last one held, one step older; FEEDBACK_NONE (zeros) until the first
    reading and without ESC telemetry."""
    if released:
        values = _ring_slot(own, (k + 1) % int(own[D_SLOTS]), n)
        for i in range(n):
            feedback[i] = values[1 + i]
        feedback[n] = FEEDBACK_ESC
        feedback[n + 1] = own[D_LATENCY] * dt
    elif feedback[n] == FEEDBACK_ESC:
        feedback[n + 1] += dt
    else:
        for i in range(n):
            feedback[i] = 0.0
        feedback[n] = FEEDBACK_NONE
        feedback[n + 1] = 0.0


@njit(cache=True, inline="always")
def _ring_slot(own: np.ndarray, slot: int, width: int) -> np.ndarray:
    """Slot `slot` of a sensor's ring (the fresh flag, then `width` values); the ring ends the section."""
    slots = int(own[D_SLOTS])
    start = own.shape[0] - slots * (width + 1) + slot * (width + 1)
    return own[start:start + width + 1]


@njit(cache=True, _nrt=False)
def _sample(s: int, own: np.ndarray, k: int, dt: float, true_state: np.ndarray, rotation: np.ndarray,
            quaternion: np.ndarray, d: np.ndarray, rotor_row: np.ndarray, out: np.ndarray, work: np.ndarray,
            n: int) -> bool:
    """Sensor s's reading now into `out` (its ring's values); False when it has none (a dropout). `work`:
    scratch."""
    if s == IMU:
        _imu_reading(own, k, dt, true_state, rotation, d, out, work, rotor_row, n)
    elif s == GNSS:
        elapsed = dt * (k - own[D_LAST]) if own[D_LAST] >= 0.0 else 0.0
        for i in range(3):
            own[G_OFFSET + i] += own[G_WALK] * math.sqrt(elapsed) * d[6 + i]
            out[i] = true_state[i] + own[G_OFFSET + i] + own[G_POSITION_STD + i] * d[i]
            out[3 + i] = true_state[3 + i] + own[G_VELOCITY_STD + i] * d[3 + i]
    elif s == MOCAP:
        if d[6] < own[M_DROPOUT]:
            return False
        for i in range(3):
            out[i] = true_state[i] + own[M_POSITION_STD] * d[i]
        for i in range(4):
            out[3 + i] = quaternion[i]
        sigma = own[M_ATTITUDE_STD]
        rotate_by_vector(out[3:7], sigma * d[3], sigma * d[4], sigma * d[5], work[0:8])
    elif s == BAROMETER:
        elapsed = dt * (k - own[D_LAST]) if own[D_LAST] >= 0.0 else 0.0
        own[B_DRIFT] += own[B_WALK] * math.sqrt(elapsed) * d[1]
        out[0] = true_state[2] + own[B_DRIFT] + own[B_STD] * d[0]
    elif s == MAGNETOMETER:
        for i in range(3):  # Rᵀ B
            value = 0.0
            for j in range(3):
                value += rotation[3 * j + i] * own[MAG_FIELD + j]
            out[i] = value + own[MAG_STD] * d[i]
    else:
        n = out.shape[0]
        state = state_at(n)
        step = own[ESC_RESOLUTION]
        for i in range(n):
            if rotor_row[P_KIND * n + i] == SPEED:
                value = rotor_row[state + i] + own[ESC_STD] * d[i]
                if step > 0.0:
                    value = step * math.floor(value / step + 0.5)
            else:
                value = math.nan
            out[i] = value
    return True


@njit(cache=True, _nrt=False)
def _faulty(p: np.ndarray, s: int, t: float, values: np.ndarray, draws: np.ndarray) -> bool:
    """Apply the sensor faults of sensor s active at time t (s) to its reading `values`; True when one of them
    loses the reading."""
    faults = section(p, S_FAULTS)
    width = int(section(p, S_HEADER)[H_FAULT_WIDTH])
    for f in range(faults.shape[0] // width if width > 0 else 0):
        q = faults[f * width:(f + 1) * width]
        if int(q[Q_SENSOR]) != s or t < q[Q_START] - 1e-12 or t >= q[Q_END] - 1e-12:
            continue
        mode = int(q[Q_MODE])
        first, count, axis = int(q[Q_FIRST]), int(q[Q_WIDTH]), int(q[Q_AXIS])
        if mode == 3:  # lost: the whole reading, or one rotor's telemetry (NaN)
            if axis < 0:
                return True
            values[first + axis] = math.nan
            continue
        low, high = (axis, axis + 1) if axis >= 0 else (0, count)
        began = q[Q_BEGAN] == 1.0
        q[Q_BEGAN] = 1.0
        for c in range(low, high):
            if mode == 0:  # stuck: held where it was when the fault began
                if not began:
                    q[Q_HELD + c] = values[first + c]
                values[first + c] = q[Q_HELD + c]
            elif mode == 1:  # offset
                values[first + c] += q[Q_VALUE]
            else:  # noise
                values[first + c] += q[Q_VALUE] * draws[int(q[Q_DRAWS]) + c]
    return False


@njit(cache=True, _nrt=False)
def _imu_reading(own: np.ndarray, k: int, dt: float, true_state: np.ndarray, rotation: np.ndarray, d: np.ndarray,
                 out: np.ndarray, work: np.ndarray, rotor_row: np.ndarray, n: int) -> None:
    """The IMU's sample: body rates now and the mean specific force since its last sample (zero acceleration at
    the first), at its position, plus the rotors' vibration, in its frame, through its error model."""
    elapsed = dt * (k - own[D_LAST]) if own[D_LAST] >= 0.0 else 0.0
    r = own[I_POSITION:I_POSITION + 3]
    acceleration = work[0:3]
    angular = work[3:6]
    if own[I_HAS_LAST] == 1.0:
        elapsed = dt * (k - own[D_LAST])
        for i in range(3):
            acceleration[i] = (true_state[3 + i] - own[I_VELOCITY + i]) / elapsed
            angular[i] = (true_state[9 + i] - own[I_RATES + i]) / elapsed
    else:
        for i in range(3):
            acceleration[i] = 0.0
            angular[i] = 0.0
    for i in range(3):
        own[I_VELOCITY + i] = true_state[3 + i]
        own[I_RATES + i] = true_state[9 + i]
    own[I_HAS_LAST] = 1.0
    acceleration[2] += GRAVITY  # a − g
    wx, wy, wz = true_state[9], true_state[10], true_state[11]
    lever = work[6:9]
    lever_arm(angular, true_state[9:12], r, lever)
    body = work[9:12]
    for i in range(3):  # Rᵀ (a − g) + lever-arm terms
        body[i] = (rotation[i] * acceleration[0] + rotation[3 + i] * acceleration[1]
                   + rotation[6 + i] * acceleration[2]) + lever[i]
    _vibration(own, rotor_row, n, elapsed, body)
    rates = work[12:15]
    force = work[15:18]
    imu_to_body = own[I_ROTATION:I_ROTATION + 9]
    for i in range(3):  # R_biᵀ
        rates[i] = imu_to_body[i] * wx + imu_to_body[3 + i] * wy + imu_to_body[6 + i] * wz
        force[i] = imu_to_body[i] * body[0] + imu_to_body[3 + i] * body[1] + imu_to_body[6 + i] * body[2]
    imu_sample(rates, force, own[I_BIAS:I_BIAS + 6], d[0:IMU_DRAWS], own[I_ERRORS:I_ERRORS + 26], out)


@njit(cache=True, _nrt=False)
def lever_arm(alpha: np.ndarray, omega: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    """α × r + ω × (ω × r) (m/s², body frame): what an accelerometer at r (m, from the centre of mass) reads
    beyond the centre of mass's specific force, for angular acceleration α (rad/s²) and rate ω (rad/s)."""
    wx, wy, wz = omega[0], omega[1], omega[2]
    cx, cy, cz = wy * r[2] - wz * r[1], wz * r[0] - wx * r[2], wx * r[1] - wy * r[0]  # ω × r
    out[0] = alpha[1] * r[2] - alpha[2] * r[1] + wy * cz - wz * cy
    out[1] = alpha[2] * r[0] - alpha[0] * r[2] + wz * cx - wx * cz
    out[2] = alpha[0] * r[1] - alpha[1] * r[0] + wx * cy - wy * cx


@njit(cache=True, _nrt=False)
def _to_body(imu_to_body: np.ndarray, values: np.ndarray, out: np.ndarray) -> None:
    """out = R_bi values: a vector of the IMU frame in the body frame (R_bi: 9, row-major)."""
    for i in range(3):
        out[i] = (imu_to_body[3 * i] * values[0] + imu_to_body[3 * i + 1] * values[1]
                  + imu_to_body[3 * i + 2] * values[2])


@njit(cache=True, _nrt=False)
def _vibration(own: np.ndarray, rotor_row: np.ndarray, n: int, elapsed: float, body: np.ndarray) -> None:
    """Add each rotor's imbalance to the specific force (body frame): u ω² / m along a direction turning with the
    rotor in its plane, u its own imbalance plus a damaged propeller's (the motor-fault row). Each rotor's angle
    advances by its spin × speed × the time since the last sample. Rotor-speed motors only (a thrust lag has no
    speed). The force is the accelerometer's only: the flight's physics does not carry it."""
    geometry, faults, state = geometry_at(n), faults_at(n), state_at(n)
    inverse_mass = 1.0 / own[I_MASS]
    for i in range(n):
        if rotor_row[P_KIND * n + i] != SPEED:
            continue
        omega = rotor_row[state + i]
        phase = own[I_IMBALANCE + n + i] + rotor_row[P_SPIN * n + i] * omega * elapsed
        phase -= 2.0 * math.pi * math.floor(phase / (2.0 * math.pi))
        own[I_IMBALANCE + n + i] = phase
        u = own[I_IMBALANCE + i] + rotor_row[faults + MOTOR_FAULTS * i + F_IMBALANCE]
        if u == 0.0:
            continue
        axis = geometry + 3 * n + 3 * i
        ax, ay, az = rotor_row[axis], rotor_row[axis + 1], rotor_row[axis + 2]
        if abs(ax) < 0.9:  # e₁ = axis × x̂, else axis × ŷ; e₂ = axis × e₁
            e1x, e1y, e1z = 0.0, az, -ay
        else:
            e1x, e1y, e1z = -az, 0.0, ax
        norm = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
        e1x, e1y, e1z = e1x / norm, e1y / norm, e1z / norm
        e2x, e2y, e2z = ay * e1z - az * e1y, az * e1x - ax * e1z, ax * e1y - ay * e1x
        amplitude = u * omega * omega * inverse_mass
        c, s = amplitude * math.cos(phase), amplitude * math.sin(phase)
        body[0] += c * e1x + s * e2x
        body[1] += c * e1y + s * e2y
        body[2] += c * e1z + s * e2z


@njit(cache=True, _nrt=False)
def _log_reading(s: int, values: np.ndarray, log: np.ndarray, work: np.ndarray) -> None:
    """A released reading into its log columns (mocap: the attitude as ZYX Euler angles)."""
    if s == MOCAP:
        for i in range(3):
            log[i] = values[i]
        euler_from_quaternion(values[3:7], log[3:6])
        return
    for i in range(values.shape[0]):
        log[i] = values[i]


@njit(cache=True, inline="always")
def _released_values(own: np.ndarray, k: int, width: int) -> np.ndarray:
    """The values of the reading released at step k (written `latency` steps ago)."""
    slots = int(own[D_SLOTS])
    return _ring_slot(own, (k + 1) % slots, width)[1:]


@njit(cache=True, _nrt=False)
def _at_measurement(e: np.ndarray, history: np.ndarray, k: int, latency: int, slots: int, out: np.ndarray) -> None:
    """The filter's position, velocity and attitude (10, into `out`) when a reading `latency` steps old was
    taken, as it is known now: its history slot plus the corrections made since (the attitude's to first order,
    then normalised); or its nominal state now."""
    if latency == 0:
        for i in range(HISTORY_STATE):
            out[i] = e[i]  # position, velocity, quaternion lead the filter's row
        return
    at = CORRECTIONS + HISTORY_WIDTH * ((k - latency) % slots)
    for i in range(6):
        out[i] = history[at + i] + history[i] - history[at + HISTORY_STATE + i]
    a = 0.5 * (history[6] - history[at + HISTORY_STATE + 6])
    b = 0.5 * (history[7] - history[at + HISTORY_STATE + 7])
    c = 0.5 * (history[8] - history[at + HISTORY_STATE + 8])
    w, x, y, z = history[at + 6], history[at + 7], history[at + 8], history[at + 9]
    out[6] = w - x * a - y * b - z * c  # q ⊗ (1, δθ/2)
    out[7] = x + w * a + y * c - z * b
    out[8] = y + w * b - x * c + z * a
    out[9] = z + w * c + x * b - y * a
    norm = math.sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8] + out[9] * out[9])
    for i in range(6, 10):
        out[i] /= norm


@njit(cache=True, _nrt=False)
def _fuse_axis(e: np.ndarray, index: int, innovation: float, variance: float) -> None:
    """Fuse a measurement of error-state component `index`."""
    ekf_fuse_component(e, index, innovation, variance)


@njit(cache=True, _nrt=False)
def _correct(e: np.ndarray, history: np.ndarray, slots: int, work: np.ndarray) -> None:
    """Add the error state to the nominal state, and to the sums of corrections the history is read with (a later
    delayed reading is compared with the past as it is now known)."""
    for i in range(3):
        history[i] += e[E_ERROR + DP + i]
        history[3 + i] += e[E_ERROR + DV + i]
        history[6 + i] += e[E_ERROR + DTHETA + i]
    ekf_inject(e)


@njit(cache=True, _nrt=False)
def _start(p: np.ndarray, e: np.ndarray, true_state: np.ndarray, quaternion: np.ndarray, released: np.ndarray,
           k: int, work: np.ndarray) -> None:
    """The filter's nominal state at its first step (see Estimator)."""
    header = section(p, S_HEADER)
    imu = section(p, 1 + IMU)
    for i in range(3):
        e[E_POSITION + i] = true_state[i]
        e[E_VELOCITY + i] = true_state[3 + i]
    imu_to_body = imu[I_ROTATION:I_ROTATION + 9]
    if header[H_EXACT] == 1.0:
        for i in range(4):
            e[E_QUATERNION + i] = quaternion[i]
        _to_body(imu_to_body, imu[I_BIAS:I_BIAS + 3], e[E_GYRO_BIAS:E_GYRO_BIAS + 3])
        _to_body(imu_to_body, imu[I_BIAS + 3:I_BIAS + 6], e[E_ACCEL_BIAS:E_ACCEL_BIAS + 3])
        return
    roll, pitch = true_state[6], true_state[7]
    if released[IMU] == 1.0:
        reading = _released_values(imu, k, 6)
        f = work[0:3]
        _to_body(imu_to_body, reading[3:6], f)
        roll = math.atan2(f[1], f[2])
        pitch = math.atan2(-f[0], math.sqrt(f[1] * f[1] + f[2] * f[2]))
    quaternion_of_euler(roll, pitch, true_state[8], e[E_QUATERNION:E_QUATERNION + 4])


@njit(cache=True, _nrt=False)
def _estimate(p: np.ndarray, k: int, dt: float, true_state: np.ndarray, quaternion: np.ndarray,
              released: np.ndarray, measured_out: np.ndarray, work: np.ndarray) -> None:
    """The filter's step: propagate with the released IMU sample, fuse the released measurements (each against
    the filter's state when it was taken), write the estimate for the controllers and the log."""
    header = section(p, S_HEADER)
    e = section(p, S_EKF)
    history = section(p, S_HISTORY)
    slots = int(header[H_HISTORY_SLOTS])
    if header[H_STARTED] == 0.0:
        _start(p, e, true_state, quaternion, released, k, work)
        header[H_STARTED] = 1.0
    imu = section(p, 1 + IMU)
    imu_to_body = imu[I_ROTATION:I_ROTATION + 9]
    if released[IMU] == 1.0:
        reading = _released_values(imu, k, 6)
        omega = work[0:3]
        force = work[3:6]
        _to_body(imu_to_body, reading[0:3], omega)
        _to_body(imu_to_body, reading[3:6], force)
        for i in range(3):
            omega[i] -= e[E_GYRO_BIAS + i]
            force[i] -= e[E_ACCEL_BIAS + i]
        elapsed = dt * (k - imu[I_RELEASED]) if imu[I_RELEASED] >= 0.0 else 0.0
        alpha = work[6:9]
        for i in range(3):
            alpha[i] = (omega[i] - e[E_OMEGA + i]) / elapsed if elapsed > 0.0 and e[E_PROPAGATED] == 1.0 else 0.0
        lever = work[9:12]  # the specific force moved from the IMU to the centre of mass
        lever_arm(alpha, omega, imu[I_POSITION:I_POSITION + 3], lever)
        for i in range(3):
            force[i] -= lever[i]
        ekf_predict(e, omega, force, elapsed)
        imu[I_RELEASED] = k
    gnss = section(p, 1 + GNSS)
    if released[GNSS] == 1.0:
        z = _released_values(gnss, k, 6)
        then = work[30:40]
        _at_measurement(e, history, k, int(gnss[D_LATENCY]), slots, then)
        for i in range(3):
            variance = gnss[G_POSITION_STD + i] ** 2 + POSITION_VARIANCE_FLOOR
            _fuse_axis(e, DP + i, z[i] - then[i], variance)
        for i in range(3):
            variance = gnss[G_VELOCITY_STD + i] ** 2 + VELOCITY_VARIANCE_FLOOR
            _fuse_axis(e, DV + i, z[3 + i] - then[3 + i], variance)
        _correct(e, history, slots, work)
    mocap = section(p, 1 + MOCAP)
    if released[MOCAP] == 1.0:
        z = _released_values(mocap, k, 7)
        then = work[30:40]
        _at_measurement(e, history, k, int(mocap[D_LATENCY]), slots, then)
        variance = mocap[M_POSITION_STD] ** 2 + POSITION_VARIANCE_FLOOR
        for i in range(3):
            _fuse_axis(e, DP + i, z[i] - then[i], variance)
        angle = work[0:3]
        rotation_vector_between(then[6:10], z[3:7], angle)
        variance = mocap[M_ATTITUDE_STD] ** 2 + ANGLE_VARIANCE_FLOOR
        for i in range(3):
            _fuse_axis(e, DTHETA + i, angle[i], variance)
        _correct(e, history, slots, work)
    barometer = section(p, 1 + BAROMETER)
    if released[BAROMETER] == 1.0:
        z = _released_values(barometer, k, 1)
        then = work[30:40]
        _at_measurement(e, history, k, int(barometer[D_LATENCY]), slots, then)
        _fuse_axis(e, DP + 2, z[0] - then[2], barometer[B_STD] ** 2 + POSITION_VARIANCE_FLOOR)
        _correct(e, history, slots, work)
    magnetometer = section(p, 1 + MAGNETOMETER)
    if released[MAGNETOMETER] == 1.0:
        z = _released_values(magnetometer, k, 3)
        then = work[30:40]
        _at_measurement(e, history, k, int(magnetometer[D_LATENCY]), slots, then)
        rotation = work[0:9]
        rotation_of_quaternion(then[6:10], rotation)
        expected = work[9:12]
        for i in range(3):  # m̂ = R̂ᵀ B
            expected[i] = (rotation[i] * magnetometer[MAG_FIELD] + rotation[3 + i] * magnetometer[MAG_FIELD + 1]
                           + rotation[6 + i] * magnetometer[MAG_FIELD + 2])
        mx, my, mz = expected[0], expected[1], expected[2]
        variance = magnetometer[MAG_STD] ** 2 + MAGNETIC_VARIANCE_FLOOR
        for i in range(3):  # Rᵀ B with R = R̂ Exp(δθ): m̂ + [m̂]× δθ, one row of [m̂]× per axis
            ekf_clear_row(e)
            if i == 0:
                e[_E_H + DTHETA + 1], e[_E_H + DTHETA + 2] = -mz, my
            elif i == 1:
                e[_E_H + DTHETA], e[_E_H + DTHETA + 2] = mz, -mx
            else:
                e[_E_H + DTHETA], e[_E_H + DTHETA + 1] = -my, mx
            ekf_fuse(e, z[i] - expected[i], variance)
        _correct(e, history, slots, work)
    # the state the controllers see
    for i in range(3):
        measured_out[i] = e[E_POSITION + i]
        measured_out[3 + i] = e[E_VELOCITY + i]
        measured_out[9 + i] = e[E_OMEGA + i]
    euler_from_quaternion(e[E_QUATERNION:E_QUATERNION + 4], measured_out[6:9])
    if measured_out.shape[0] >= 16:  # the IMU's specific force at the centre of mass, for the wrench observers
        for i in range(3):
            measured_out[12 + i] = e[E_FORCE + i]
        measured_out[15] = 1.0 if e[E_PROPAGATED] == 1.0 else 0.0
    at = CORRECTIONS + HISTORY_WIDTH * (k % slots)
    for i in range(HISTORY_STATE):
        history[at + i] = e[i]
    for i in range(CORRECTIONS):
        history[at + HISTORY_STATE + i] = history[i]
    log = section(p, S_LOG)
    at = log.shape[0] - len(ESTIMATE_COLUMNS)
    for i in range(9):
        log[at + i] = measured_out[i]
    for i in range(3):
        log[at + 18 + i] = e[E_GYRO_BIAS + i]
        log[at + 21 + i] = e[E_ACCEL_BIAS + i]
    if e[E_CHANGED] == 1.0:  # the 1σ columns keep their values while P does
        e[E_CHANGED] = 0.0
        for i in range(9):
            log[at + 9 + i] = ekf_std(e, i)
        for i in range(3):
            log[at + 24 + i] = ekf_std(e, DBG + i)
            log[at + 27 + i] = ekf_std(e, DBA + i)
