"""The redundant octorotors fly what a hexarotor cannot: seven reversible rotors hold level hover, position and yaw
after the total loss of one (the shipped octorotor_rotor_loss), reversible thrust goes negative end to end, and the
estimating allocators identify a partial fault on eight rotors."""

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario


def fly(scenario):
    keep = KeepLog()
    result = build_simulation(scenario).run([keep])
    return result, keep.log


@pytest.mark.slow
def test_seven_reversible_rotors_hold_the_pose_after_a_total_loss() -> None:
    scenario = load_scenario("octorotor_rotor_loss")
    assert scenario.rotor_count == 8 and scenario.airframe.rotors[0].thrust_min == -8.0
    result, log = fly(scenario.with_allocation("constrained_oracle"))
    assert result.status == "completed"
    assert result.metrics.post_fault_position_rms_m < 3e-3  # measured 1.5 mm
    assert result.metrics.attitude_angle_max_deg < 5.0
    after = log.time > 5.0
    assert np.all(log.thrust_delivered[after, 0] == 0.0)  # rotor 1 is gone
    assert log.thrust_delivered[after, 1:].min() < -0.05  # reversible: a rotor pushes down to hold the pose
    # The flight stack's detection isolates rotor 1 and recovers; the blind nominal allocation does not.
    fdi, _ = fly(scenario)
    assert fdi.status == "completed" and fdi.metrics.post_fault_position_rms_m < 0.06  # measured 25 mm
    assert any(e.kind == "rotor_isolated" and "rotor 1:" in e.message for e in fdi.events)
    nominal, _ = fly(scenario.with_allocation("nominal"))
    assert nominal.metrics.post_fault_position_rms_m > 0.3  # measured 442 mm


@pytest.mark.slow
def test_rls_identifies_a_partial_fault_among_eight_rotors() -> None:
    text = ('duration = 20.0\n[vehicle]\nairframe = "tilted_octorotor"\n[reference]\ntype = "circle"\n'
            '[allocation]\ntype = "rls"\n[[faults]]\nrotors = [3]\neffectiveness = 0.6\nstart = 8.0\n')
    result, _ = fly(scenario_from(text))
    estimate = np.array(result.metrics.effectiveness_estimate)
    assert result.status == "completed" and estimate.shape == (8,)
    np.testing.assert_allclose(estimate, [1, 1, 0.6, 1, 1, 1, 1, 1], atol=5e-3)  # measured 0.60001
