"""The fault modes beyond loss of effectiveness: the table's known answers (stuck, bias, oscillating, overlaps),
the thrust MuJoCo actually applies (Λ · motor thrust + offset, which the rotor stage writes into ctrl), the events,
and scenario validation of the new keys."""

import math

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.faults.schedule import Fault, FaultSchedule
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.schema import ScenarioError


def test_the_table_gives_the_known_answers() -> None:
    schedule = FaultSchedule.of([
        Fault((1, 2), (0.5, 0.5), 1.0),                                   # scale
        Fault((2,), (1.0,), 2.0, mode="bias", value=-0.5),                # bias on top
        Fault((3,), (0.0,), 1.0, end=3.0, mode="stuck", value=2.5),       # stuck, then recovers
        Fault((4,), (0.6,), 1.0, mode="oscillate", amplitude=0.5, frequency=0.25),
    ])
    effectiveness, offset = schedule.effectiveness_and_offset(0.5)
    np.testing.assert_array_equal(effectiveness, 1.0)
    np.testing.assert_array_equal(offset, 0.0)
    effectiveness, offset = schedule.effectiveness_and_offset(2.0)  # oscillation at a quarter period: 0.6 + 0.5
    np.testing.assert_allclose(effectiveness, [0.5, 0.5, 0.0, 1.0, 1.0, 1.0], rtol=1e-15)
    np.testing.assert_array_equal(offset, [0.0, -0.5, 2.5, 0.0, 0.0, 0.0])
    effectiveness, offset = schedule.effectiveness_and_offset(3.0 + 2.0 / 3.0)  # sin = −√3/2: clipped at 0
    assert effectiveness[2] == 1.0 and offset[2] == 0.0
    assert effectiveness[3] == pytest.approx(max(0.6 - 0.5 * math.sqrt(3) / 2, 0.0), abs=1e-12)
    effectiveness, _ = schedule.effectiveness_and_offset(5.0)  # sin(2π · 0.25 · 4) = 0
    assert effectiveness[3] == pytest.approx(0.6, abs=1e-12)


def fly(faults: str, duration: float = 3.0):
    text = f'duration = {duration}\n[reference]\ntype = "hover"\n[allocation]\ntype = "nominal"\n{faults}'
    simulation = build_simulation(scenario_from(text))
    keep = KeepLog()
    result = simulation.run([keep])
    return result, keep.log


def test_mujoco_applies_the_stuck_thrust_and_the_bias() -> None:
    """Rotor 2 stuck at 3 N and rotor 5 with a +1.5 N bias from 1 s: MuJoCo's actuator force is exactly 3 N, and
    the biased rotor's force exceeds the unbiased motor thrust by exactly 1.5 N."""
    _, healthy = fly("")
    result, log = fly('[[faults]]\ntype = "stuck"\nrotors = [2]\nthrust = 3.0\nstart = 1.0\n'
                      '[[faults]]\ntype = "bias"\nrotors = [5]\noffset = 1.5\nstart = 1.0\n')
    after = log.time >= 1.0
    np.testing.assert_array_equal(log.thrust_delivered[after, 1], 3.0)
    before = log.time < 1.0 - 1e-9
    np.testing.assert_array_equal(log.thrust_delivered[before], healthy.thrust_delivered[before])
    # With a 20 ms motor lag the delivered thrust is the motor state plus the bias; the motor follows the command.
    motor = log.thrust_delivered[after, 4] - 1.5
    command = log.thrust_command[after, 4]
    assert np.abs(motor[-500:] - command[-500:]).max() < 0.05
    kinds = [e.kind for e in result.events]
    assert "fault_start" in kinds and "rotor_lost" not in kinds
    messages = [e.message for e in result.events if e.kind == "fault_start"]
    assert "rotors 2: thrust stuck at 3 N" in messages and "rotors 5: thrust error of +1.5 N" in messages


@pytest.mark.parametrize("max_thrust", [10.0, 7.0])
def test_a_biased_rotor_delivers_no_more_than_its_range(max_thrust: float) -> None:
    """A +8 N bias on a rotor at hover thrust (4.79 N) would be 12.8 N and a −6 N bias would pull: MuJoCo's
    forcerange holds the delivered thrust at the maximum and at 0 N, and every rotor stays within its range."""
    vehicle = "" if max_thrust == 10.0 else f"[vehicle]\nmax_thrust = {max_thrust}\n"
    _, log = fly(f'{vehicle}[[faults]]\ntype = "bias"\nrotors = [1]\noffset = 8.0\nstart = 1.0\n'
                 '[[faults]]\ntype = "bias"\nrotors = [4]\noffset = -6.0\nstart = 1.0\n', duration=1.2)
    onset = (log.time >= 1.0) & (log.time < 1.02)  # before the motors have turned round
    np.testing.assert_array_equal(log.thrust_delivered[onset, 0], max_thrust)
    np.testing.assert_array_equal(log.thrust_delivered[onset, 3], 0.0)
    assert log.thrust_delivered.min() >= 0.0 and log.thrust_delivered.max() <= max_thrust


@pytest.mark.parametrize("thrust, limits, message", [
    (10.000001, "", "faults[1].thrust: 10.000001 N is outside rotor 2's range 0.0 to 10.0 N"),
    (7.0, "[vehicle]\nmax_thrust = 6.0\n", "faults[1].thrust: 7.0 N is outside rotor 2's range 0.0 to 6.0 N"),
])
def test_a_rotor_cannot_be_stuck_beyond_its_range(thrust: float, limits: str, message: str) -> None:
    text = (f'duration = 1\n[reference]\ntype = "hover"\n{limits}[[faults]]\ntype = "stuck"\nrotors = [2]\n'
            f"thrust = {thrust}\nstart = 0.5\n")
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        build_simulation(scenario_from(text))
    ideal = text.replace(limits, "") + "[vehicle]\nthrust_limits = false\n"  # ideal actuators have no range
    build_simulation(scenario_from(ideal))


def test_an_oscillation_not_slower_than_half_the_control_rate_is_refused() -> None:
    """The fault is sampled once per control step: at 200 Hz control, 100 Hz would be sin(πk) = 0 at every step
    (the oscillation vanishes) and anything faster aliases."""
    text = ('duration = 1\n[simulation]\ncontrol_rate = 200\ntimestep = 0.001\n[reference]\ntype = "hover"\n'
            '[[faults]]\ntype = "oscillating"\nrotors = [1]\neffectiveness = 0.5\namplitude = 0.1\nstart = 0\n'
            "frequency = {}\n")
    for frequency in (100.5, 100.0):
        with pytest.raises(ScenarioError, match=rf"faults\[1\]\.frequency: {frequency} Hz is not below half the "
                                                r"control rate \(100\.0 Hz; simulation\.control_rate\)"):
            build_simulation(scenario_from(text.format(frequency)))
    build_simulation(scenario_from(text.format(99.9)))


def test_mujoco_applies_the_oscillating_effectiveness() -> None:
    _, log = fly('[[faults]]\ntype = "oscillating"\nrotors = [1]\neffectiveness = 0.7\namplitude = 0.2\n'
                 'frequency = 2.0\nstart = 1.0\n')
    after = log.time >= 1.0
    expected = 0.7 + 0.2 * np.sin(2 * np.pi * 2.0 * (log.time[after] - 1.0))
    np.testing.assert_allclose(log.effectiveness[after, 0], expected, atol=1e-12)
    assert log.effectiveness[after, 0].min() < 0.51 and log.effectiveness[after, 0].max() > 0.89


def test_a_rotor_stuck_at_zero_is_reported_lost() -> None:
    result, _ = fly('[[faults]]\ntype = "stuck"\nrotors = [3]\nthrust = 0.0\nstart = 1.0\n', duration=1.5)
    lost = [e for e in result.events if e.kind == "rotor_lost"]
    assert len(lost) == 1 and lost[0].message.startswith("rotor 3:")


@pytest.mark.parametrize("entry, message", [
    ('type = "stuck"\nrotors = [1]\nthrust = -1.0\nstart = 1.0', "faults[1].thrust"),
    ('type = "stuck"\nrotors = [1]\nthrust = 1.0\nstart = 1.0\nramp = 1.0', "faults[1].ramp: unknown key"),
    ('type = "bias"\nrotors = [1]\nstart = 1.0', "faults[1].offset"),
    ('type = "oscillating"\nrotors = [1, 2]\neffectiveness = [0.5]\namplitude = 0.1\nfrequency = 1.0\nstart = 0.0',
     "faults[1].effectiveness"),
    ('type = "oscillating"\nrotors = [1]\neffectiveness = 0.5\namplitude = 0.1\nfrequency = 0.0\nstart = 0.0',
     "faults[1].frequency"),
    ('type = "bias"\nrotors = [1]\noffset = 1.0\nstart = 2.0\nend = 1.0', "faults[1].end"),
])
def test_bad_fault_keys_name_the_key(entry: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        scenario_from(f'duration = 3\n[reference]\ntype = "hover"\n[[faults]]\n{entry}\n')


def test_overlapping_stuck_faults_hold_one_value_and_biases_add() -> None:
    schedule = FaultSchedule.of([Fault((2,), (0.0,), 1.0, mode="stuck", value=3.0),
                                 Fault((2,), (0.0,), 1.5, mode="stuck", value=3.0),
                                 Fault((2,), (1.0,), 1.0, mode="bias", value=0.5),
                                 Fault((2,), (1.0,), 1.0, mode="bias", value=0.25)])
    effectiveness, offset = schedule.effectiveness_and_offset(2.0)
    assert effectiveness[1] == 0.0 and offset[1] == 3.75  # 3 N stuck (not 6) plus 0.75 N of bias


DETECTED = """
duration = 8.0
[vehicle]
airframe = "hexarotor_ppnnpn"
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "{allocation}"
[[faults]]
rotors = [1]
effectiveness = {effectiveness}
start = 5.0
{detected}
"""


def _detected_flight(effectiveness: float, detected: bool, allocation: str = "fdi"):
    from hexarotor.scenario.parse import parse_scenario

    text = DETECTED.format(allocation=allocation, effectiveness=effectiveness,
                           detected="detected = true" if detected else "")
    simulation = build_simulation(parse_scenario(text, "test.toml"))
    keep = KeepLog()
    simulation.run([keep])
    return keep


def test_a_detected_fault_is_taken_by_fdi_at_its_start_instead_of_after_its_residual_test() -> None:
    """PX4's detected failure: the flight controller is told rotor 1's loss at 5 s. fdi declares it at 5.000 s
    (its own detector, undetected: later), and holds the position closer; a partial loss it would ignore (below its
    threshold) is allocated with the told Λ̂."""
    found = _detected_flight(0.0, detected=False)
    told = _detected_flight(0.0, detected=True)
    isolated = {name: [e.time_s for e in keep.events if e.kind == "rotor_isolated"]
                for name, keep in (("found", found), ("told", told))}
    assert isolated["told"] == [pytest.approx(5.0, abs=1e-9)]
    assert isolated["found"][0] > 5.05
    errors = {name: np.max(np.linalg.norm(keep.log.position[keep.log.time > 5.0] - [0.0, 0.0, 1.0], axis=1))
              for name, keep in (("found", found), ("told", told))}
    assert errors["told"] < errors["found"]
    partial = _detected_flight(0.5, detected=True).log
    estimate = partial.column("effectiveness_estimate")[:, 0]
    np.testing.assert_array_equal(estimate[partial.time < 5.0 - 1e-9], 1.0)
    np.testing.assert_array_equal(estimate[partial.time >= 5.0 - 1e-9], 0.5)
    assert np.all(_detected_flight(0.5, detected=False).log.column("effectiveness_estimate")[:, 0] == 1.0)


def test_a_detected_fault_is_refused_by_an_allocation_without_a_detector() -> None:
    with pytest.raises(ScenarioError, match="detected = true"):
        _detected_flight(0.0, detected=True, allocation="nominal")
