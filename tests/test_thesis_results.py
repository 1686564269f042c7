"""The thesis's headline result, reproduced in MuJoCo, against the numbers of an independent reference simulation
of the same equations (docs/equations.md, "Reference results"; measured values in README.md).

Bands: the reference numbers are given to one or two digits and come from another implementation (integrator
details, event timing), so millimetre-scale figures must agree within ±50 % and the nominal allocation's 0.41 m
drift within ±5 %."""

import math

import pytest

from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario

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


def within(value: float, reference: float, band: float) -> bool:
    return abs(value - reference) <= band * reference


MM = 1e-3


def test_ideal_actuators_match_the_reference_simulation(ideal: dict) -> None:
    # Reference (ideal actuators, δ = 2): nominal 0.41 m (z 0.40 m), adaptive 0.9 mm (last 5 s 0.8 mm),
    # oracle 0.01 mm. Measured here: 416.4 mm (z 405.0), 0.944 mm (0.774), 0.014 mm.
    nominal, adaptive, oracle = (ideal[a] for a in ALLOCATIONS)
    assert within(nominal.post_fault_position_rms_m, 0.41, 0.05)
    assert within(nominal.post_fault_axis_rms_m[2], 0.40, 0.05)
    assert within(adaptive.post_fault_position_rms_m, 0.9 * MM, 0.5)
    assert within(adaptive.final_position_rms_m, 0.8 * MM, 0.5)
    assert within(oracle.post_fault_position_rms_m, 0.01 * MM, 0.5)


def test_altitude_suffers_most_under_nominal_allocation(ideal: dict, realistic: dict) -> None:
    for results in (ideal, realistic):
        x, y, z = results["nominal"].post_fault_axis_rms_m
        assert z > x and z > y


def test_realistic_actuators_match_the_reference_simulation(realistic: dict) -> None:
    # Reference (20 ms lag, 0-10 N, δ = 0.1): adaptive 10 mm (last 5 s 7 mm), oracle 1.4 mm (0.6 mm); the
    # nominal allocation drifts by about 0.41 m as with ideal actuators. Measured here: 11.5 (5.7), 1.3 (0.6), 416.7.
    nominal, adaptive, oracle = (realistic[a] for a in ALLOCATIONS)
    assert within(nominal.post_fault_position_rms_m, 0.41, 0.05)
    assert within(adaptive.post_fault_position_rms_m, 10 * MM, 0.5)
    assert within(adaptive.final_position_rms_m, 7 * MM, 0.5)
    assert within(oracle.post_fault_position_rms_m, 1.4 * MM, 0.5)
    assert within(oracle.final_position_rms_m, 0.6 * MM, 0.5)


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
