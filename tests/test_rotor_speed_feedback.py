"""The rotor-speed feedback the engine hands a controller or allocator that asks for it (a kernel of one more
argument, hexarotor.controllers.kernel): the onboard suite's ESC telemetry, held between readings and aged, lost
with a sensor fault; the true speeds with a sensor model of the state alone; none for thrust-lag rotors. A probe
allocator (tests/rotor_speed_probe.py) keeps what it was handed as its logged state."""

import numpy as np
import pytest
from conftest import KeepLog
from rotor_speed_probe import SpeedProbe, WrongProbe

from hexarotor.physics.rotors import FEEDBACK_ESC, FEEDBACK_NONE, FEEDBACK_TRUE
from hexarotor.plugins import registry
from hexarotor.plugins.registry import Plugin, plugins, register
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import parse_scenario

X500 = """
duration = 0.4
[vehicle]
airframe = "{airframe}"
[reference]
type = "hover"
position = [0.2, 0.0, 1.0]
[allocation]
type = "{allocation}"
{sensors}
"""
ESC = """
[sensors]
type = "onboard"
[sensors.imu]
[sensors.esc]
update_rate = 250.0
latency = 0.003
noise_std = 0.0
"""


@pytest.fixture
def probes(monkeypatch: pytest.MonkeyPatch) -> None:
    """The probes registered as a user's module would, for this test only."""
    monkeypatch.setitem(registry._REGISTRY, "allocation", plugins("allocation"))
    register(Plugin("allocation", "speed_probe", "records the rotor-speed feedback",
                    lambda v, c: SpeedProbe(c.vehicle.allocation_matrix)))
    register(Plugin("allocation", "wrong_probe", "a kernel of the wrong arity",
                    lambda v, c: WrongProbe(c.vehicle.allocation_matrix)))


def flown(sensors: str, airframe: str = "x500", faults: str = ""):
    """The log of a probe flight and the feedback it was handed: speeds (steps × N), source, age (s)."""
    text = X500.format(airframe=airframe, allocation="speed_probe", sensors=sensors) + faults
    simulation = build_simulation(parse_scenario(text, "probe.toml"))
    keep = KeepLog()
    simulation.run([keep])
    state, n = keep.log.allocator_state, simulation.vehicle.rotor_count
    return keep.log, state[:, :n], state[:, n], state[:, n + 1]


def held(readings: np.ndarray) -> np.ndarray:
    """Each column's last finite value (forward fill; NaN before the first)."""
    out = readings.copy()
    for k in range(1, len(out)):
        missing = np.isnan(out[k])
        out[k, missing] = out[k - 1, missing]
    return out


def test_esc_telemetry_is_held_between_readings_and_aged(probes: None) -> None:
    """250 Hz at 1 kHz, 3 ms late: the feedback is the last released reading, its age 3 ms when it arrives and 1
    ms more each step after; the reading is the rotor speed the ESC sampled (noise off), 3 steps earlier; no
    feedback (zeros, FEEDBACK_NONE) before the first reading."""
    log, speeds, source, age = flown(ESC)
    readings = np.column_stack([log.column(f"rotor_speed_measured_{i}")[:, 0] for i in range(1, 5)])
    released = np.isfinite(readings[:, 0])
    first = int(np.argmax(released))
    assert first == 3 and released.sum() == 100
    assert np.all(source[:first] == FEEDBACK_NONE) and np.all(speeds[:first] == 0.0)
    assert np.all(source[first:] == FEEDBACK_ESC)
    np.testing.assert_array_equal(speeds[first:], held(readings)[first:])
    steps_since = np.arange(len(age)) - np.maximum.accumulate(np.where(released, np.arange(len(age)), 0))
    np.testing.assert_allclose(age[first:], 0.003 + 0.001 * steps_since[first:], atol=1e-12)
    assert age[first:].max() == pytest.approx(0.006)
    # the same flight with a sensor model of the state alone: the true speeds, now; the ESC's are 3 steps old
    _, true_speeds, true_source, true_age = flown("")
    assert np.all(true_source == FEEDBACK_TRUE) and np.all(true_age == 0.0)
    sampled = np.flatnonzero(released)
    np.testing.assert_allclose(readings[sampled], true_speeds[sampled - 3], rtol=1e-12)
    assert np.abs(np.diff(true_speeds, axis=0)).max() > 1.0  # the speeds move: the comparison can fail


def test_lost_esc_telemetry_leaves_the_last_reading_ageing(probes: None) -> None:
    fault = """
[[faults]]
type = "sensor"
sensor = "esc"
mode = "lost"
start = 0.1
end = 0.2
"""
    log, speeds, source, age = flown(ESC, faults=fault)
    time = log.time
    during = (time > 0.105) & (time < 0.2)
    assert np.all(source[during] == FEEDBACK_ESC)
    assert np.ptp(speeds[during], axis=0).max() == 0.0  # held
    assert age[during].max() > 0.09 and np.all(np.diff(age[during]) == pytest.approx(0.001))
    assert age[time > 0.21].max() < 0.0065  # fresh again after the fault


def test_no_feedback_without_esc_telemetry_or_for_thrust_lag_rotors(probes: None) -> None:
    _, speeds, source, age = flown(ESC.replace("[sensors.esc]\nupdate_rate = 250.0\nlatency = 0.003\n"
                                               "noise_std = 0.0\n", ""))
    assert np.all(source == FEEDBACK_NONE) and np.all(speeds == 0.0) and np.all(age == 0.0)
    _, speeds, source, _ = flown("", airframe="thesis_hexarotor")  # thrust-lag motors: no speed to read
    assert np.all(source == FEEDBACK_NONE) and np.all(np.isnan(speeds))


def test_a_kernel_of_the_wrong_arity_is_named(probes: None) -> None:
    text = X500.format(airframe="x500", allocation="wrong_probe", sensors="")
    simulation = build_simulation(parse_scenario(text, "probe.toml"))
    with pytest.raises(TypeError, match="wrong_kernel takes 11 arguments: 9 are its stage's"):
        simulation.run()
