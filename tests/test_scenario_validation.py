"""Scenario validation: one test per kind of bad input, each checking the one-line message."""

import pytest

from hexarotor.scenario.parse import load_scenario, parse_scenario, shipped_scenarios
from hexarotor.scenario.schema import ScenarioError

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


def test_a_key_in_a_table_that_takes_none() -> None:
    message = error_for(GOOD + '[disturbance]\ntype = "none"\nforce = [1.0, 0.0, 0.0]\n')
    assert message.endswith("disturbance.force: unknown key (allowed here: type)"), message


def test_key_of_another_reference_type() -> None:
    message = error_for(GOOD.replace("position = [0.0, 0.0, 1.0]", "radius = 2.0"))
    assert "reference.radius: unknown key" in message and "position" in message


def test_unknown_reference_type() -> None:
    message = error_for(GOOD.replace('"hover"', '"spiral"'))
    assert "reference.type" in message and '"circle"' in message


def test_wrong_type() -> None:
    assert "duration: must be a number in (0, 1e+07], got 'long'" in error_for(GOOD.replace("5.0", '"long"'))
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
    assert "faults[1].start: -1.0 is out of range; must be a number in [0, 1e+07]" in message


def test_rotor_number_out_of_range() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1, 7]\neffectiveness = 0.5\nstart = 1.0\n")
    assert "faults[1].rotors[1]: must be a rotor number 1 to 6 (the vehicle has 6 rotors), got 7" in message


def test_rotor_listed_twice() -> None:
    assert "listed twice" in error_for(GOOD + "[[faults]]\nrotors = [2, 2]\neffectiveness = 0.5\nstart = 1.0\n")


def test_effectiveness_count_must_match_rotors() -> None:
    message = error_for(GOOD + "[[faults]]\nrotors = [1, 2]\neffectiveness = [0.5, 0.6, 0.7]\nstart = 1.0\n")
    assert "faults[1].effectiveness: needs one value per rotor (2)" in message


def test_fault_end_before_start_plus_ramp() -> None:
    fault = '[[faults]]\nrotors = "all"\neffectiveness = 0.5\nstart = 1.0\nramp = 2.0\nend = 2.5\n'
    message = error_for(GOOD + fault)
    assert "faults[1].end: must be after start + ramp (3 s)" in message


def test_a_fault_must_start_before_the_flight_ends_unless_duration_is_overridden() -> None:
    fault = "[[faults]]\nrotors = [1]\neffectiveness = 0.5\nstart = 1.0\n[[faults]]\nrotors = [2]\n" \
            "effectiveness = 0.5\nstart = {start}\n"
    # The last control step of a 5 s flight at 1 kHz is at 4.999 s: a fault may start there, not later.
    assert parse_scenario(GOOD + fault.format(start=4.999), "ok.toml").faults.faults[1].start == 4.999
    for late in (4.9995, 5.0):
        assert error_for(GOOD + fault.format(start=late)) == (
            f"bad.toml: faults[2].start: {late} s is after the flight's last control step (4.999 s; duration, "
            "simulation.control_rate)")
    shortened = parse_scenario(GOOD + fault.format(start=5.0), "ok.toml", duration=0.5)  # a quick look: allowed
    assert shortened.duration == 0.5 and len(shortened.faults.faults) == 2


@pytest.mark.parametrize(("offset", "shown"), [("1e308", "1e+308"), ("-1e308", "-1e+308"), ("10000.5", "10000.5")])
def test_a_bias_beyond_any_rotor_is_refused(offset: str, shown: str) -> None:  # two 1e308 on one rotor: inf
    fault = f'[[faults]]\ntype = "bias"\nrotors = [1]\noffset = {offset}\nstart = 1.0\n'
    assert error_for(GOOD + fault) == (f"bad.toml: faults[1].offset: {shown} is out of range; must be a number in "
                                       "[-10000, 10000]")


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


def test_a_misspelled_table_is_told_the_tables() -> None:
    message = error_for(GOOD + "[vehical]\ntilt_deg = 40\n")
    assert "vehical: unknown key" in message
    assert "tables: [simulation], [vehicle]" in message and "[[faults]]" in message


def test_a_byte_order_mark_is_accepted(tmp_path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert load_scenario(str(path)).duration == 5.0


def test_duration_on_the_command_line_stands_in_for_a_missing_one(tmp_path) -> None:
    path = tmp_path / "no_duration.toml"
    path.write_text(GOOD.replace("duration = 5.0", ""))
    with pytest.raises(ScenarioError, match="duration: missing"):
        load_scenario(str(path))
    assert load_scenario(str(path), duration=2.5).duration == 2.5
    with pytest.raises(ScenarioError, match=r"--duration: .* out of range"):
        load_scenario(str(path), duration=-1.0)


def test_an_explicit_end_of_inf_means_never() -> None:
    fault = "[[faults]]\nrotors = [1]\neffectiveness = 0.5\nstart = 1.0\nend = inf\n"
    scenario = parse_scenario(GOOD + fault, "a.toml")
    assert scenario.faults.faults[0].end == float("inf")
    assert "faults[1].end: must be a finite number or inf, got nan" in error_for(GOOD + fault.replace("inf", "nan"))
    assert "finite number or inf, got -inf" in error_for(GOOD + fault.replace("inf", "-inf"))
    assert "duration: must be a finite number, got inf" in error_for(GOOD.replace("5.0", "inf"))


@pytest.mark.parametrize(("text", "control"), [
    (GOOD.replace("5.0", "0.0005"), "0.001 s at 1000 Hz"),
    (GOOD.replace("5.0", "1e-6"), "0.001 s at 1000 Hz"),
    (GOOD.replace("5.0", "5") + "[simulation]\ntimestep = 0.1\ncontrol_rate = 0.1\n", "10 s at 0.1 Hz"),
])
def test_a_flight_shorter_than_one_control_period_is_refused(text: str, control: str) -> None:
    message = error_for(text)
    assert "duration:" in message and "shorter than one control period" in message and control in message


def test_a_duration_override_shorter_than_one_control_period_is_refused() -> None:
    scenario = parse_scenario(GOOD, "a.toml")
    with pytest.raises(ScenarioError, match=r"--duration: 0\.0005 s is shorter than one control period"):
        scenario.with_duration(0.0005)
    assert scenario.with_duration(0.001).duration == 0.001


@pytest.mark.parametrize(("vehicle", "expected"), [
    ("inertia = [0.01, 0.01, 1.0]", "vehicle.inertia: [0.01, 0.01, 1.0] is not a physical body"),
    ("arm_length = 1e-9", "vehicle.arm_length: 1e-09 is out of range; must be a number in [0.01, 1000]"),
    ("inertia = [0.0, 0.01, 0.01]", "vehicle.inertia[0]: 0.0 is out of range"),
])
def test_vehicles_the_model_cannot_take_are_named(vehicle: str, expected: str) -> None:
    assert expected in error_for(GOOD + f"[vehicle]\n{vehicle}\n")


def test_an_empty_allocation_override_is_refused() -> None:
    with pytest.raises(ScenarioError, match="--allocation: unknown allocation ''"):
        parse_scenario(GOOD, "a.toml").with_allocation("")
