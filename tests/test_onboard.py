"""The onboard sensor suite in the engine (hexarotor.sensing.onboard) and the error-state Kalman filter in the loop
(hexarotor.estimation.ekf): the readings against an independent computation from the logged true states, their
schedules and latencies, determinism across a batch, the filter exact on exact data, its consistency (NEES) on
noisy data, and the scenario checks."""

import math
import re

import numpy as np
import pytest
from conftest import KeepLog

from hexarotor.engine import BatchFlight
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import parse_scenario
from hexarotor.scenario.schema import ScenarioError
from hexarotor.sensing.imu import imu_rotation

G = 9.81
#: An aggressive flight of the thesis vehicle (fully actuated: it tilts only when told): a 1 m circle in 4 s while
#: it rolls and pitches ±20° at 0.5 and 0.7 Hz and turns its yaw ±90°.
CIRCLE = """
duration = {duration}
[simulation]
floor = false
seed = {seed}
[reference]
type = "circle"
radius = 1.0
period = 4.0
[attitude]
type = "lissajous"
amplitude_deg = [20.0, 20.0, 90.0]
frequency = [0.5, 0.7, 0.2]
[allocation]
type = "nominal"
[sensors]
type = "onboard"
{sensors}
[estimator]
{estimator}
"""
EXACT_MOCAP = """
[sensors.imu]
position = [0.03, -0.02, 0.01]
orientation_deg = [0.0, 0.0, 90.0]
[sensors.mocap]
latency = 0.005
position_noise_std = 0.0
attitude_noise_std_deg = 0.0
"""


def flown(text: str):
    """(simulation, log) of one flight of scenario `text`."""
    simulation = build_simulation(parse_scenario(text, "test.toml"))
    keep = KeepLog()
    simulation.run([keep])
    return simulation, keep.log


def flown_together(texts: list[str]) -> list[KeepLog]:
    """The kept logs and events of scenarios `texts` flown as one batch."""
    simulations = [build_simulation(parse_scenario(text, "test.toml")) for text in texts]
    keeps = [KeepLog() for _ in texts]
    BatchFlight(simulations).run([[keep] for keep in keeps])
    return keeps


def column(log, name: str) -> np.ndarray:
    return log.column(name)[:, 0]


def rotations(log) -> np.ndarray:
    """R (rows × 3 × 3, body to world) of the logged true ZYX angles."""
    phi, theta, psi = log.attitude.T
    c, s = np.cos, np.sin
    r = np.empty((len(phi), 3, 3))
    r[:, 0] = np.stack([c(psi) * c(theta), c(psi) * s(theta) * s(phi) - s(psi) * c(phi),
                        c(psi) * s(theta) * c(phi) + s(psi) * s(phi)], axis=1)
    r[:, 1] = np.stack([s(psi) * c(theta), s(psi) * s(theta) * s(phi) + c(psi) * c(phi),
                        s(psi) * s(theta) * c(phi) - c(psi) * s(phi)], axis=1)
    r[:, 2] = np.stack([-s(theta), c(theta) * s(phi), c(theta) * c(phi)], axis=1)
    return r


def test_noise_free_imu_readings_are_the_lever_arm_formula_of_the_logged_true_states() -> None:
    """Gyroscope: R_biᵀ ω. Accelerometer: R_biᵀ [Rᵀ (Δv/Δt − g) + (Δω/Δt) × r + ω × (ω × r)], the mean specific
    force at r over the sample interval, computed here in NumPy from the log's true states alone."""
    _, log = flown(CIRCLE.format(duration=2.0, seed=1, sensors=EXACT_MOCAP, estimator='type = "truth"'))
    r = np.array([0.03, -0.02, 0.01])
    imu_to_body = imu_rotation((0.0, 0.0, 90.0))
    omega = log.angular_velocity
    gyro = np.stack([column(log, f"imu_gyro_{a}") for a in "xyz"], axis=1)
    np.testing.assert_allclose(gyro, omega @ imu_to_body, atol=1e-12)  # (R_biᵀ ω as rows: ω R_bi)
    dt = 1e-3
    acceleration = np.diff(log.velocity, axis=0) / dt
    angular = np.diff(omega, axis=0) / dt
    rotation = rotations(log)[1:]
    body = np.einsum("nji,nj->ni", rotation, acceleration + np.array([0.0, 0.0, G]))
    body += np.cross(angular, r) + np.cross(omega[1:], np.cross(omega[1:], r))
    accel = np.stack([column(log, f"imu_accel_{a}") for a in "xyz"], axis=1)
    np.testing.assert_allclose(accel[1:], body @ imu_to_body, atol=1e-9)
    first = rotations(log)[0].T @ [0.0, 0.0, G] + np.cross(omega[0], np.cross(omega[0], r))
    np.testing.assert_allclose(accel[0], imu_to_body.T @ first, atol=1e-9)  # no interval yet: zero acceleration
    assert np.max(np.abs(body[:, 0])) > 1.0  # the flight does accelerate sideways (the test can see an error)


def test_each_sensor_samples_at_its_rate_and_arrives_after_its_latency() -> None:
    sensors = """
[sensors.imu]
update_rate = 300.0
[sensors.gnss]
update_rate = 10.0
latency = 0.1
[sensors.barometer]
update_rate = 50.0
latency = 0.013
[sensors.magnetometer]
[sensors.mocap]
dropout_probability = 0.5
"""
    _, log = flown(CIRCLE.format(duration=1.0, seed=3, sensors=sensors, estimator='type = "truth"'))
    time = log.time
    fresh = {name: np.flatnonzero(np.isfinite(column(log, name)))
             for name in ("imu_gyro_x", "gnss_x", "barometer_altitude", "magnetometer_x", "mocap_x")}
    assert len(fresh["imu_gyro_x"]) == 300  # 300 Hz on the 1 kHz grid: its mean rate kept
    np.testing.assert_allclose(time[fresh["gnss_x"]], 0.1 + 0.1 * np.arange(9), atol=1e-12)
    np.testing.assert_allclose(time[fresh["barometer_altitude"]], 0.013 + 0.02 * np.arange(50), atol=1e-12)
    assert len(fresh["magnetometer_x"]) == 50
    assert 60 < len(fresh["mocap_x"]) < 140  # half of 200 dropped out
    # a GNSS fix is the position it was 0.1 s before it arrived (plus its noise, σ 0.3 m)
    arrived = fresh["gnss_x"]
    error = column(log, "gnss_x")[arrived] - log.position[arrived - 100, 0]
    assert np.all(np.abs(error) < 5 * 0.3 + 0.05)


def test_the_readings_are_the_same_in_a_batch_as_alone() -> None:
    sensors = """
[sensors.imu]
part = "bmi088"
[sensors.gnss]
[sensors.barometer]
[sensors.magnetometer]
"""
    texts = [CIRCLE.format(duration=0.5, seed=seed, sensors=sensors, estimator='type = "ekf"') for seed in (5, 6, 7)]
    alone = [flown(text)[1] for text in texts]
    keeps = flown_together(texts)
    for one, kept in zip(alone, keeps, strict=True):
        batch = kept.log
        assert one.data.shape == batch.data.shape
        np.testing.assert_array_equal(one.data, batch.data)  # NaN where no sample, in the same places
    assert not np.array_equal(column(alone[0], "imu_gyro_x"), column(alone[1], "imu_gyro_x"))  # seeds differ


def test_with_exact_data_the_filter_follows_the_true_state_through_an_aggressive_flight() -> None:
    """All noise off, exact initialisation, the IMU off the centre of mass and turned, mocap 5 ms late: within
    1 mm, 1 mm/s and 0.01° at every step (issue 32)."""
    _, log = flown(CIRCLE.format(duration=6.0, seed=1, sensors=EXACT_MOCAP,
                                 estimator='type = "ekf"\ninitial = "exact"'))
    estimate = np.stack([column(log, f"estimate_{a}") for a in ("x", "y", "z", "vx", "vy", "vz")], axis=1)
    assert np.max(np.abs(estimate[:, :3] - log.position)) < 1e-3
    assert np.max(np.abs(estimate[:, 3:] - log.velocity)) < 1e-3
    angles = np.stack([column(log, f"estimate_{a}") for a in ("roll", "pitch", "yaw")], axis=1)
    wrapped = np.angle(np.exp(1j * (angles - log.attitude)))
    assert np.degrees(np.max(np.abs(wrapped))) < 0.01
    assert np.degrees(np.max(np.abs(log.attitude[:, :2]))) > 10.0  # it did tilt


CONSISTENCY = """
[sensors.imu]
part = "bmi088"
[sensors.gnss]
latency = 0.0
position_random_walk = 0.0
[sensors.barometer]
drift_random_walk = 0.0
[sensors.magnetometer]
"""


@pytest.mark.slow
def test_the_filter_is_consistent_over_fifty_seeded_flights() -> None:
    """NEES per component: over M = 50 flights, the mean of e²/σ² (e the estimate's error, σ the filter's own 1σ)
    at each checked time lies within the 95 % bounds of χ²(M)/M at ≥ 80 % of the checks (a perfectly consistent
    filter: 95 %; the log has each quantity's own σ, not the covariance's cross terms, and Euler-angle errors are
    compared with the body-axis σ of the attitude), and its average over the flight within [0.6, 1.6] for every
    component. (The magnetometer fused as a heading alone, its field's vertical part ignored, gave yaw 6.1.)"""
    runs = 50
    texts = [CIRCLE.format(duration=10.0, seed=seed, sensors=CONSISTENCY, estimator='type = "ekf"')
             for seed in range(runs)]
    keeps = flown_together(texts)
    logs = [keep.log for keep in keeps]
    checked = np.arange(2000, 10000, 250)  # after the first 2 s (the start's large σ), every 0.25 s
    names = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")
    truth = {"x": 0, "y": 1, "z": 2}
    low, high = [float(x) for x in np.quantile(np.random.default_rng(0).chisquare(runs, 200_000) / runs,
                                               [0.025, 0.975])]
    outside = 0
    for index, name in enumerate(names):
        errors = []
        for log in logs:
            if index < 3:
                true = log.position[:, truth[name]]
            elif index < 6:
                true = log.velocity[:, index - 3]
            else:
                true = log.attitude[:, index - 6]
            error = column(log, f"estimate_{name}") - true
            if index >= 6:
                error = np.angle(np.exp(1j * error))
            errors.append((error / column(log, f"estimate_std_{name}"))[checked] ** 2)
        nees = np.mean(errors, axis=0)
        outside += int(np.sum((nees < low) | (nees > high)))
        assert 0.6 < np.mean(nees) < 1.6, (name, np.mean(nees))
    assert outside <= 0.2 * len(names) * len(checked), outside


@pytest.mark.parametrize(("sensors", "estimator", "key"), [
    ("[sensors.imu]\ngyroscope_noise_density = -1.0", 'type = "truth"', "sensors.imu.gyroscope_noise_density"),
    ("[sensors.imu]\nupdate_rate = 2000.0", 'type = "truth"', "sensors.imu.update_rate"),
    ("[sensors.gnss]\nlatency = 5.0", 'type = "truth"', "sensors.gnss.latency"),
    ("[sensors.imu]\nposition = [1.0, 0.0, 0.0]", 'type = "truth"', "sensors.imu.position"),
    ("[sensors.imu]", 'type = "ekf"', "estimator.type"),
    ("[sensors.mocap]", 'type = "ekf"', "estimator.type"),
    ("[sensors.esc]", 'type = "truth"', "sensors.esc"),
    ("[sensors.imu]\nunknown = 1", 'type = "truth"', "sensors.imu.unknown"),
    ("", 'type = "truth"', "sensors"),
    # (a hostile-input review: each of these once gave a traceback, NumPy warnings or a flight of nonsense)
    ("[sensors.imu]\naccelerometer_random_walk = 1e308\n[sensors.mocap]", 'type = "ekf"',
     "sensors.imu.accelerometer_random_walk"),
    ("[sensors.imu]\nposition = [1e300, 0.0, 0.0]", 'type = "truth"', "sensors.imu.position[0]"),
    ("[sensors.imu]\nscale_factor = [-1.0, 0, 0, 0, 0, 0]", 'type = "truth"', "sensors.imu.scale_factor[0]"),
    ("[sensors.imu]\nrotor_imbalance = 0.005", 'type = "truth"', "sensors.imu.rotor_imbalance"),
    ("[sensors.imu]\n[sensors.mocap]", 'type = "ekf"\ninitial_position_std = 1e300',
     "estimator.initial_position_std"),
    ("[sensors.magnetometer]\nfield = [1e300, 0.0, 0.0]", 'type = "truth"', "sensors.magnetometer.field[0]"),
])
def test_bad_sensor_tables_are_refused_naming_the_key(sensors: str, estimator: str, key: str) -> None:
    text = CIRCLE.format(duration=1.0, seed=1, sensors=sensors, estimator=estimator)
    with pytest.raises(ScenarioError, match=re.escape(f"test.toml: {key}")):
        parse_scenario(text, "test.toml")


def test_an_estimator_needs_the_onboard_sensors() -> None:
    text = 'duration = 1.0\n[reference]\ntype = "hover"\n[estimator]\ntype = "ekf"\n'
    with pytest.raises(ScenarioError, match=r"estimator\.type"):
        parse_scenario(text, "test.toml")
    assert math.isfinite(parse_scenario(text.replace("ekf", "truth"), "test.toml").duration)


VIBRATION = """
duration = 3.0
[vehicle]
airframe = "x500"
[simulation]
floor = false
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "prioritized"
[sensors]
type = "onboard"
[sensors.imu]
rotor_imbalance = {imbalance}
[[faults]]
type = "propeller_damage"
rotors = [1]
thrust_factor = 1.0
torque_factor = 1.0
imbalance = {damage}
start = 0.0
"""


def vibration_peak(imbalance: str, damage: float) -> tuple[float, float, float, float]:
    """(peak frequency Hz, its amplitude m/s² from the Welch spectrum of the accelerometer's x, rotor 1's mean speed
    rad/s, the vehicle's mass kg) of a hover of the x500."""
    from scipy.signal import welch

    simulation, log = flown(VIBRATION.format(imbalance=imbalance, damage=damage))
    last = slice(1000, None)  # after the first second
    accel = column(log, "imu_accel_x")[last]
    frequencies, density = welch(accel - accel.mean(), fs=1000.0, nperseg=1000, window="hann")
    peak = int(np.argmax(density))
    band = slice(peak - 3, peak + 4)  # the Hann window spreads a line over a few bins
    power = float(np.sum(density[band]) * (frequencies[1] - frequencies[0]))
    speed = float(np.mean(log.column("rotor_speed")[last, 0]))
    return float(frequencies[peak]), math.sqrt(2.0 * power), speed, simulation.vehicle.mass


def test_a_damaged_propeller_shakes_the_accelerometer_at_its_rotation_frequency_in_proportion_to_its_imbalance():
    """The imbalance u of rotor 1 turns a force u ω² with it: the accelerometer's x shows a line at ω/2π whose
    amplitude is u ω² / m (a closed form), and twice the imbalance gives twice the line."""
    low = vibration_peak("0.0", 2e-5)
    high = vibration_peak("0.0", 4e-5)
    for frequency, _, speed, _ in (low, high):
        assert abs(frequency - speed / (2 * math.pi)) <= 1.5  # within the 1 Hz bins
    expected = [u * speed ** 2 / mass for u, (_, _, speed, mass) in ((2e-5, low), (4e-5, high))]
    assert low[1] == pytest.approx(expected[0], rel=0.1)
    assert high[1] == pytest.approx(expected[1], rel=0.1)
    assert high[1] / low[1] == pytest.approx(2.0, rel=0.05)
    # without any imbalance there is no line: the spectrum is the flight's own, far below
    assert vibration_peak("0.0", 0.0)[1] < 0.05 * low[1]
    # every rotor a little out of balance (their angles apart): the line of the rotors' common frequency
    frequency, amplitude, speed, mass = vibration_peak("1e-6", 0.0)
    assert abs(frequency - speed / (2 * math.pi)) <= 1.5 and 0.2 < amplitude / (1e-6 * speed ** 2 / mass) < 4.0


ROTOR_LOSS = """
duration = 12.0
[vehicle]
airframe = "hexarotor_ppnnpn"
[simulation]
seed = 4
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "fdi"
[[faults]]
rotors = [1]
effectiveness = 0.0
start = 5.0
{sensing}
"""
PX4_LIKE = """
[sensors]
type = "onboard"
[sensors.imu]
part = "icm42688p"
[sensors.mocap]
[estimator]
type = "ekf"
"""


@pytest.mark.slow
def test_fdi_on_the_estimate_isolates_a_lost_rotor_and_holds_the_vehicle_as_on_the_true_state() -> None:
    """hexarotor_ppnnpn loses rotor 1 at 5 s; fdi observes the wrench from the IMU's specific force and the
    filtered gyro (the onboard suite with its filter) instead of the true velocity's derivative. It isolates
    rotor 1 (and no other) and holds the position within 10 cm, as on the true state."""
    for sensing in ("", PX4_LIKE):
        simulation = build_simulation(parse_scenario(ROTOR_LOSS.format(sensing=sensing), "test.toml"))
        keep = KeepLog()
        result = simulation.run([keep])
        log = keep.log
        assert result.status == "completed"
        isolated = [e for e in keep.events if e.kind == "rotor_isolated"]
        assert [e.message.split(":")[0] for e in isolated] == ["rotor 1"], isolated
        assert 5.0 <= isolated[0].time_s < 5.5
        after = log.time > 5.0
        error = np.linalg.norm(log.position[after] - [0.0, 0.0, 1.0], axis=1)
        assert np.max(error) < 0.10, (sensing != "", np.max(error))


SENSOR_FAULTS = """
duration = 3.0
[vehicle]
airframe = "x500"
[simulation]
floor = false
seed = 9
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "prioritized"
[sensors]
type = "onboard"
[sensors.imu]
[sensors.gnss]
latency = 0.0
[sensors.esc]
[estimator]
type = "ekf"
{faults}
"""


def sensor_fault(sensor: str, mode: str, axis: str = "all", value: float = 0.0, start: float = 1.0,
                 end: float = 2.0) -> str:
    return (f'[[faults]]\ntype = "sensor"\nsensor = "{sensor}"\nmode = "{mode}"\naxis = "{axis}"\nvalue = {value}\n'
            f"start = {start}\nend = {end}\n")


def test_sensor_faults_stick_offset_add_noise_and_lose_readings_in_their_window_only() -> None:
    faults = (sensor_fault("gyroscope", "stuck", "x") + sensor_fault("accelerometer", "offset", "z", 1.5)
              + sensor_fault("gyroscope", "noise", "y", 0.2) + sensor_fault("gnss", "lost")
              + sensor_fault("esc", "lost", "2"))
    simulation = build_simulation(parse_scenario(SENSOR_FAULTS.format(faults=faults), "test.toml"))
    keep = KeepLog()
    simulation.run([keep])
    log = keep.log
    _, clean = flown(SENSOR_FAULTS.format(faults=sensor_fault("gyroscope", "noise", "y", 0.0, 0.0, 0.001)))
    time = log.time
    inside = (time >= 1.0 - 1e-9) & (time < 2.0 - 1e-9)
    gyro_x = column(log, "imu_gyro_x")
    assert np.all(gyro_x[inside] == gyro_x[inside][0]) and np.ptp(log.angular_velocity[inside, 0]) > 0.0
    np.testing.assert_allclose(gyro_x[~inside], log.angular_velocity[~inside, 0], atol=1e-12)
    accel_z = column(log, "imu_accel_z")
    # the first faulty sample: until then both flights are the same (the faults then steer this one apart)
    assert accel_z[inside][0] - column(clean, "imu_accel_z")[inside][0] == pytest.approx(1.5, abs=1e-9)
    np.testing.assert_array_equal(accel_z[time < 1.0], column(clean, "imu_accel_z")[time < 1.0])
    noise = column(log, "imu_gyro_y") - log.angular_velocity[:, 1]
    assert np.std(noise[inside]) == pytest.approx(0.2, rel=0.1)
    assert np.max(np.abs(noise[~inside])) < 1e-12
    fixes = np.isfinite(column(log, "gnss_x"))
    assert not np.any(fixes[inside]) and np.any(fixes[time >= 2.0])
    std = column(log, "estimate_std_x")
    assert std[inside][-1] > 1.5 * std[time < 1.0][-1]  # dead reckoning on the IMU: its σ grows,
    assert std[-1] < 0.7 * std[inside][-1]  # and falls again once the fixes are back
    esc = np.isfinite(column(log, "rotor_speed_measured_2"))
    assert not np.any(esc[inside]) and np.all(np.isfinite(column(log, "rotor_speed_measured_1"))[::2][inside[::2]])
    starts = [e.message for e in keep.events if e.kind == "fault_start"]
    assert "sensor gnss: lost" in starts and "sensor gyroscope: stuck (axis x)" in starts


@pytest.mark.parametrize(("faults", "key"), [
    (sensor_fault("mocap", "lost"), "faults[1].sensor"),
    (sensor_fault("esc", "lost", "9"), "faults[1].axis"),
    (sensor_fault("gyroscope", "offset", "w"), "faults[1].axis"),
    (sensor_fault("gyroscope", "noise", "x", -1.0), "faults[1].value"),
    (sensor_fault("gyroscope", "lost", start=2.0, end=1.0), "faults[1].end"),
    (sensor_fault("gnss", "lost", "x"), "faults[1].axis"),
])
def test_bad_sensor_faults_are_refused_naming_the_key(faults: str, key: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(f"test.toml: {key}")):
        parse_scenario(SENSOR_FAULTS.format(faults=faults), "test.toml")


def test_a_sensor_fault_needs_the_onboard_suite() -> None:
    text = 'duration = 1.0\n[reference]\ntype = "hover"\n' + sensor_fault("gyroscope", "lost", start=0.5, end=0.8)
    with pytest.raises(ScenarioError, match="onboard"):
        parse_scenario(text, "test.toml")


BIASED = """
[sensors.imu]
part = "bmi088"
gyroscope_random_walk = 0.0
accelerometer_random_walk = 0.0
turn_on_bias = [0.01, -0.015, 0.008, 0.15, -0.1, 0.2]
[sensors.gnss]
[sensors.barometer]
[sensors.magnetometer]
"""


@pytest.mark.slow
def test_the_biases_converge_within_the_time_the_docs_state() -> None:
    """A BMI088 with a turn-on bias of 0.008–0.015 rad/s and 0.1–0.2 m/s² (no walk: the truth stays put), GNSS,
    barometer and magnetometer, the aggressive flight: 10 s after the start every gyro bias is known within
    2·10⁻³ rad/s, the accelerometer's z within 0.02 m/s² and x, y within 0.05 m/s² (docs/sensing.md), each error
    within 4 of the filter's own σ, over four seeds."""
    true = np.array([0.01, -0.015, 0.008, 0.15, -0.1, 0.2])
    texts = [CIRCLE.format(duration=10.0, seed=seed, sensors=BIASED, estimator='type = "ekf"') for seed in range(4)]
    keeps = flown_together(texts)
    bounds = np.array([2e-3, 2e-3, 2e-3, 0.05, 0.05, 0.02])
    for keep in keeps:
        log = keep.log
        estimate = np.array([column(log, f"estimate_{kind}_bias_{a}")[-1]
                             for kind in ("gyroscope", "accelerometer") for a in "xyz"])
        std = np.array([column(log, f"estimate_std_{kind}_bias_{a}")[-1]
                        for kind in ("gyroscope", "accelerometer") for a in "xyz"])
        error = np.abs(estimate - true)
        assert np.all(error < bounds), (error, bounds)
        assert np.all(error < 4 * std), (error, std)
        start = np.array([column(log, f"estimate_{kind}_bias_{a}")[0] for kind in ("gyroscope", "accelerometer")
                          for a in "xyz"])
        assert np.all(np.abs(start - true) > 0.5 * np.abs(true))  # it did start unknowing (0)
