"""The thesis's headline result, reproduced in MuJoCo (issue acceptance criteria; numbers in README.md)."""

import math

import pytest

from hexarotor.scenario import load_scenario
from hexarotor.setup import build_simulation

ALLOCATIONS = ("nominal", "adaptive", "oracle")


def fly_all(name: str) -> dict:
    scenario = load_scenario(name)
    results = {}
    for allocation in ALLOCATIONS:
        result = build_simulation(scenario.with_allocation(allocation)).run()
        assert result.status == "completed", (name, allocation)
        results[allocation] = result.metrics
    return results


@pytest.fixture(scope="module")
def ideal() -> dict:
    return fly_all("circle_fault_ideal")


@pytest.fixture(scope="module")
def realistic() -> dict:
    return fly_all("circle_fault")


def test_ideal_adaptive_recovers_nearly_the_fault_free_tracking(ideal: dict) -> None:
    nominal, adaptive, oracle = (ideal[a] for a in ALLOCATIONS)
    assert adaptive.post_fault_position_rms_m <= 0.05 * nominal.post_fault_position_rms_m
    assert adaptive.final_position_rms_m <= 1e-3
    assert oracle.post_fault_position_rms_m <= adaptive.post_fault_position_rms_m


def test_altitude_suffers_most_under_nominal_allocation(ideal: dict, realistic: dict) -> None:
    for results in (ideal, realistic):
        x, y, z = results["nominal"].post_fault_axis_rms_m
        assert z > x and z > y


def test_realistic_adaptive_recovers(realistic: dict) -> None:
    nominal, adaptive, oracle = (realistic[a] for a in ALLOCATIONS)
    assert adaptive.post_fault_position_rms_m <= 0.10 * nominal.post_fault_position_rms_m
    assert oracle.post_fault_position_rms_m <= adaptive.post_fault_position_rms_m


def test_gains_shape_the_step_response() -> None:
    # Thesis Fig. 4.4: K₁ = K₂ = I overshoots and settles in seconds; high gains settle fast without overshoot.
    from conftest import KeepLog

    def response(name: str):
        keep = KeepLog()
        build_simulation(load_scenario(name)).run([keep])
        log = keep.log
        x = log.position[:, 0]
        settled = abs(x - 1.0) > 0.02
        settle_time = log.time[settled.nonzero()[0][-1] + 1] if settled.any() else 0.0
        return x.max() - 1.0, settle_time

    low_overshoot, low_settle = response("gains_low")
    high_overshoot, high_settle = response("gains_high")
    # Error dynamics with K₁ = K₂ = 1, m = 2 kg: eigenvalues −0.75 ± 0.66i, ζ = 0.75, overshoot e^(−πζ/√(1−ζ²)).
    zeta = 0.75
    assert low_overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=0.1)
    assert 3.0 < low_settle < 10.0
    assert high_overshoot < 0.01 and high_settle < 1.0


def test_attitude_recovery_converges_to_zero() -> None:
    result = build_simulation(load_scenario("attitude_recovery")).run()
    assert result.status == "completed"
    from conftest import KeepLog

    keep = KeepLog()
    build_simulation(load_scenario("attitude_recovery")).run([keep])
    assert abs(keep.log.attitude[-1]).max() < 1e-3


def test_euler_singularity_is_reported_not_crashed() -> None:
    result = build_simulation(load_scenario("euler_singularity")).run()
    assert result.status == "completed"
    assert any(e.kind == "euler_reexpressed" for e in result.events)


def test_passing_the_singularity_is_an_event() -> None:
    from dataclasses import replace

    scenario = replace(load_scenario("attitude_recovery").with_duration(0.5), initial_attitude=(0.0, 1.57, 0.0))
    result = build_simulation(scenario).run()
    assert result.status == "completed"
    assert [e.kind for e in result.events if e.kind.startswith("euler_singularity")] == [
        "euler_singularity", "euler_singularity_end"
    ]
