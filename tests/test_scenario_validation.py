"""Scenario validation: one test per kind of bad input, each checking the one-line message."""

import pytest

from hexarotor.scenario import load_scenario, parse_scenario, shipped_scenarios
from hexarotor.schema import ScenarioError

GOOD = """
name = "ok"
duration = 5.0
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
"""


def error_for(text: str) -> str:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(text, "bad.toml")
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("bad.toml: ")
    return message


def test_good_scenario_parses() -> None:
    scenario = parse_scenario(GOOD, "good.toml")
    assert scenario.duration == 5.0 and scenario.allocation == "adaptive"


@pytest.mark.parametrize("name", list(shipped_scenarios()))
def test_shipped_scenarios_are_valid(name: str) -> None:
    assert load_scenario(name).description


def test_unknown_top_level_key() -> None:
    message = error_for("speed = 3\n" + GOOD)
    assert "speed: unknown key" in message and "duration" in message


def test_unknown_key_in_a_section() -> None:
    message = error_for(GOOD + "[vehicle]\ntilt = 40\n")
    assert "vehicle.tilt: unknown key" in message and "tilt_deg" in message


def test_key_of_another_reference_type() -> None:
    message = error_for(GOOD.replace("position = [0.0, 0.0, 1.0]", "radius = 2.0"))
    assert "reference.radius: unknown key" in message and "position" in message


def test_unknown_reference_type() -> None:
    message = error_for(GOOD.replace('"hover"', '"spiral"'))
    assert "reference.type" in message and '"circle"' in message


def test_wrong_type() -> None:
    assert "duration: must be a number > 0, got 'long'" in error_for(GOOD.replace("5.0", '"long"'))
    assert "must be a list of 3 numbers" in error_for(GOOD.replace("[0.0, 0.0, 1.0]", "[0.0, 1.0]"))
    assert "thrust_limits: must be true or false" in error_for(GOOD + "[vehicle]\nthrust_limits = 1\n")


def test_boolean_is_not_a_number() -> None:
    assert "duration: must be a number" in error_for(GOOD.replace("5.0", "true"))


def test_not_a_finite_number() -> None:
    assert "duration: must be a finite number, got nan" in error_for(GOOD.replace("5.0", "nan"))
    assert "must be a finite number, got inf" in error_for(GOOD.replace("[0.0, 0.0, 1.0]", "[0.0, inf, 1.0]"))


def test_missing_required_key() -> None:
    assert "duration: missing" in error_for(GOOD.replace("duration = 5.0", ""))
    assert "reference.type: missing" in error_for(GOOD.replace('type = "hover"', ""))
    assert "reference: missing" in error_for('duration = 1.0\n')


def test_effectiveness_out_of_range() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1]\neffectiveness = 1.2\nstart = 1.0\n")
    assert "faults[1].effectiveness: 1.2 is out of range; must be a number or a list of numbers in [0, 1]" in message


def test_negative_time() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1]\neffectiveness = 0.5\nstart = -1.0\n")
    assert "faults[1].start: -1.0 is out of range; must be a number ≥ 0" in message


def test_rotor_number_out_of_range() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1, 7]\neffectiveness = 0.5\nstart = 1.0\n")
    assert "faults[1].rotors[1]: must be a rotor number 1 to 6, got 7" in message


def test_rotor_listed_twice() -> None:
    assert "listed twice" in error_for(GOOD + "[[faults]]\nrotors = [2, 2]\neffectiveness = 0.5\nstart = 1.0\n")


def test_effectiveness_count_must_match_rotors() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1, 2]\neffectiveness = [0.5, 0.6, 0.7]\nstart = 1.0\n")
    assert "faults[1].effectiveness: needs one value per rotor (2)" in message


def test_fault_end_before_start_plus_ramp() -> None:
    fault = '[[faults]]\nrotors = "all"\neffectiveness = 0.5\nstart = 1.0\nramp = 2.0\nend = 2.5\n'
    message = error_for(GOOD + fault)
    assert "faults[1].end: must be after start + ramp (3 s)" in message


def test_control_rate_must_divide_the_physics_rate() -> None:
    message = error_for(GOOD + "[simulation]\ntimestep = 0.001\ncontrol_rate = 300\n")
    assert "simulation.control_rate: 300 Hz must divide the physics rate 1/timestep = 1000 Hz" in message


def test_tilt_out_of_range() -> None:
    assert "vehicle.tilt_deg: 95.0 is out of range; must be a number in [0, 90)" in error_for(
        GOOD + "[vehicle]\ntilt_deg = 95.0\n"
    )


def test_step_times_must_increase() -> None:
    text = GOOD.replace('type = "hover"', 'type = "step"') + "times = [2.0, 1.0]\npositions = [[0,0,1],[0,0,2]]\n"
    assert "reference.times: must increase strictly" in error_for(text)


def test_step_needs_one_position_per_time() -> None:
    text = GOOD.replace('type = "hover"', 'type = "step"') + "times = [2.0]\npositions = [[0,0,1],[0,0,2]]\n"
    assert "reference.positions: needs one position per time" in error_for(text)


def test_section_must_be_a_table() -> None:
    assert "vehicle: must be a table" in error_for('vehicle = 3\n' + GOOD)


def test_faults_must_be_an_array_of_tables() -> None:
    assert "faults: must be an array of tables" in error_for(GOOD.replace('name = "ok"', 'faults = 3'))


def test_invalid_toml() -> None:
    assert "not valid TOML" in error_for("duration = = 3")


def test_missing_file(tmp_path) -> None:
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(str(tmp_path / "absent.toml"))
    with pytest.raises(ScenarioError, match=r"shipped: .*circle_fault"):
        load_scenario("no_such_scenario")


def test_degrees_at_the_interface_radians_inside() -> None:
    scenario = parse_scenario(GOOD + "[initial]\nattitude_deg = [90.0, 0.0, 180.0]\n", "a.toml")
    assert scenario.initial_attitude == pytest.approx((1.5707963, 0.0, 3.1415926), abs=1e-6)
