"""The same scenario and seed give identical results; another seed changes only what is random."""

import numpy as np
from conftest import KeepLog

from hexarotor.io.summary import run_summary
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario


def fly(scenario):
    keep = KeepLog()
    result = build_simulation(scenario).run([keep])
    return run_summary(scenario, result), keep.log


def test_two_runs_give_identical_metrics_and_logs() -> None:
    scenario = load_scenario("circle_fault").with_duration(14.0)
    first, first_log = fly(scenario)
    second, second_log = fly(scenario)
    assert first["metrics"] == second["metrics"]
    assert first["events"] == second["events"]
    np.testing.assert_array_equal(first_log.data, second_log.data)


def test_sensor_noise_follows_the_seed() -> None:
    from dataclasses import replace

    from hexarotor.physics.sensors import GaussianSensors

    base = load_scenario("hover").with_duration(2.0)
    noisy = replace(base, sensors=GaussianSensors((0.01,) * 3 + (0.02,) * 3 + (0.001,) * 6))
    a, _ = fly(noisy)
    b, _ = fly(noisy)
    c, _ = fly(replace(noisy, seed=1))
    quiet, _ = fly(base)
    assert a["metrics"] == b["metrics"]
    assert a["metrics"] != c["metrics"]
    assert a["metrics"] != quiet["metrics"]
