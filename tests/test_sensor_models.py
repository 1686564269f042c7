"""The realistic sensor model: delay, sample-and-hold and bias on a known sequence; with nothing set it measures
exactly what the Gaussian model does; a position bias moves the vehicle by the bias; a flight run twice on the
same batch (whose rows hold the delay ring) repeats itself."""

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.engine import BatchFlight
from hexarotor.physics.sensors import RealisticSensors, realistic_kernel
from hexarotor.scenario.build import build_simulation


def test_delay_hold_and_bias_on_a_known_sequence() -> None:
    """True state k at step k; delay 3, hold 2, bias 0.5: the measurement is k − 3 (at least 0, the first state)
    plus 0.5, refreshed at even steps and held at odd ones."""
    sensors = RealisticSensors(bias=(0.5,) * 12, delay_steps=3, hold_steps=2)
    p = sensors.kernel().parameters.copy()
    measured = np.full(12, np.nan)
    seen = []
    for k in range(10):
        realistic_kernel(np.full(12, float(k)), np.zeros(12), p, measured)
        seen.append(measured[0])
    expected = [max(k - k % 2 - 3, 0) + 0.5 for k in range(10)]
    assert seen == expected


HOVER = """
duration = 6.0
[simulation]
seed = 3
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
[sensors]
{sensors}
"""
NOISE = "position_noise_std = 0.01\nvelocity_noise_std = 0.02\nattitude_noise_std_deg = 0.2\n"


def log_of(sensors: str):
    simulation = build_simulation(scenario_from(HOVER.format(sensors=sensors)))
    keep = KeepLog()
    assert simulation.run([keep]).status == "completed"
    return keep.log


@pytest.mark.slow
def test_with_nothing_set_it_is_the_gaussian_model_bit_for_bit() -> None:
    np.testing.assert_array_equal(log_of('type = "realistic"\n' + NOISE).data, log_of(NOISE).data)


@pytest.mark.slow
def test_a_position_bias_moves_the_vehicle_by_the_bias() -> None:
    log = log_of('type = "realistic"\nposition_bias = [0.0, 0.0, 0.05]')
    assert log.position[-1, 2] == pytest.approx(0.95, abs=1e-4)  # it believes it is 5 cm higher


@pytest.mark.slow
def test_a_delayed_flight_on_one_batch_repeats_itself() -> None:
    scenario = scenario_from(HOVER.format(sensors='type = "realistic"\ndelay_steps = 20\nhold_steps = 5\n' + NOISE))
    flight = BatchFlight([build_simulation(scenario), build_simulation(scenario)])
    logs = []
    for _ in range(2):
        sinks = [[KeepLog()], [KeepLog()]]
        flight.run(sinks)
        logs.append(sinks[0][0].log.data)
    np.testing.assert_array_equal(logs[0], logs[1])
    assert np.abs(sinks[0][0].log.position[-1] - [0, 0, 1]).max() < 0.05
