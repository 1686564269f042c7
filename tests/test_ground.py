"""The floor and the landing gear (hexarotor.physics.ground, hexarotor.vehicle.landing_gear): only the feet touch the
floor, the default gear of every airframe, its tip-over and propeller-strike angles against closed forms, a drop's
impact speed against free fall, crashes (too fast, too tilted, off the gear), standing on the ground, taking off,
landing and cutting the motors, the contact model changing nothing away from the floor, and a batch equal to its
vehicles flown alone."""

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import KeepLog

from hexarotor.cli.main import main
from hexarotor.engine import BatchFlight
from hexarotor.physics import ground as ground_stage
from hexarotor.physics.ground import contact_model
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario, parse_scenario
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle import landing_gear as gear_table
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.airframe import load_airframe, parse_airframe, shipped_airframes
from hexarotor.vehicle.builder import FLOOR, foot_geom
from hexarotor.vehicle.model import VehicleError, VehicleOverrides, apply_overrides, build_model

G = 9.81
#: A flight of the thesis vehicle with ideal rotors (no lag) and every command zero: it falls freely.
FALL = """
duration = {duration}
[vehicle]
motor_time_constant = 0.0
[initial]
position = [0.0, 0.0, {z}]
attitude_deg = [{roll}, 0.0, 0.0]
[reference]
type = "hover"
position = [0.0, 0.0, {z}]
[controller]
type = "open_loop"
times = [0.0]
thrusts = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
"""


def fall(z: float, roll: float = 0.0, duration: float = 1.0) -> str:
    return FALL.format(z=z, roll=roll, duration=duration)


def flown(text: str):
    """(simulation, result, log) of one flight of scenario `text`."""
    simulation = build_simulation(parse_scenario(text, "test.toml"))
    keep = KeepLog()
    result = simulation.run([keep])
    return simulation, result, keep


def test_only_the_feet_touch_the_floor_and_the_flying_model_detects_no_contact() -> None:
    model = build_model()
    gear = read_vehicle(model).landing_gear
    assert gear is not None and gear.count == 4
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    floor = model.geom(FLOOR).id
    feet = {model.geom(foot_geom(i)).id for i in range(1, gear.count + 1)}
    assert model.npair == gear.count
    pairs = {frozenset((int(a), int(b))) for a, b in zip(model.pair_geom1, model.pair_geom2, strict=True)}
    assert pairs == {frozenset((foot, floor)) for foot in feet}
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    twin = contact_model(model)
    assert not twin.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT  # the original is left as it was
    # standing on the floor, the twin finds exactly one contact per foot, and nothing else
    data = mujoco.MjData(twin)
    data.qpos[2] = gear.standing_height() - 1e-4
    mujoco.mj_forward(twin, data)
    assert data.ncon == gear.count
    assert {int(c.geom1) for c in data.contact[: data.ncon]} | {int(c.geom2) for c in data.contact[: data.ncon]} \
        == feet | {floor}


@pytest.mark.parametrize("name", sorted(shipped_airframes()))
def test_the_default_gear_of_every_airframe_carries_it_below_its_propellers(name: str) -> None:
    airframe = load_airframe(name)
    gear = airframe.gear()
    positions, axes, radii = airframe.positions(), airframe.axes(), airframe.propeller_radii()
    assert gear.count == gear_table.DEFAULT_FEET
    # the feet's lowest surface is below every propeller disc and the hub
    lowest = gear_table.lowest_point(positions, axes, radii, airframe.visual.hub_height)
    assert np.min(gear.feet[:, 2]) - gear.foot_radius < lowest
    assert gear_table.support_distance(gear.feet) > 0.0
    assert gear_table.problem(gear, positions, axes, radii) is None
    tip = gear_table.tip_over_angle(gear.feet, gear.foot_radius)
    strike = gear_table.strike_angle(gear.feet, gear.foot_radius, positions, axes, radii)
    assert gear.impact_tilt_max == pytest.approx(min(tip, strike, math.radians(45.0)), abs=1e-12)
    assert math.radians(15.0) < gear.impact_tilt_max <= math.radians(45.0)
    # the compiled model says the same
    read = read_vehicle(build_model(VehicleOverrides(), airframe)).landing_gear
    np.testing.assert_allclose(read.feet, gear.feet, atol=1e-12)
    assert (read.foot_radius, read.impact_speed_max, read.impact_tilt_max) == pytest.approx(
        (gear.foot_radius, gear.impact_speed_max, gear.impact_tilt_max))


def test_the_default_gear_follows_an_arm_length_override() -> None:
    airframe = load_airframe("x500")
    longer = apply_overrides(airframe, VehicleOverrides(arm_length=2.0 * float(np.linalg.norm(
        airframe.rotors[0].position))))
    assert np.hypot(*longer.gear().feet[0, :2]) == pytest.approx(2.0 * np.hypot(*airframe.gear().feet[0, :2]))


def test_tip_over_and_propeller_strike_angles_against_closed_forms() -> None:
    a, h, rho = 0.1, 0.15, 0.01
    feet = np.array([[a, a, -h], [-a, a, -h], [-a, -a, -h], [a, -a, -h]])
    # the centre of mass over the edge x = a, at height h + ρ
    assert gear_table.tip_over_angle(feet, rho) == pytest.approx(math.atan2(a, h + rho), abs=1e-12)
    # one flat rotor at (L, 0, 0), radius R: tilted by θ towards it the disc's lowest point, −(L + R) sin θ, meets
    # the lowest feet's, −a sin θ − h cos θ − ρ, where (L + R − a) sin θ − h cos θ = ρ
    length, radius = 0.3, 0.12
    big = math.hypot(length + radius - a, h)
    expected = math.atan2(h, length + radius - a) + math.asin(rho / big)
    strike = gear_table.strike_angle(feet, rho, np.array([[length, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]),
                                     np.array([radius]))
    assert strike == pytest.approx(expected, abs=1e-8)


def test_a_drop_touches_down_at_the_free_fall_speed_and_a_faster_one_crashes() -> None:
    gear = read_vehicle(build_model()).landing_gear
    touching = gear.standing_height()
    low, high = touching + 0.15, touching + 0.4  # √(2 g h): 1.72 m/s (survived), 2.80 m/s (a crash at 2 m/s)
    _, result, keep = flown(fall(low))
    touchdowns = [e for e in keep.events if e.kind == "touchdown"]
    assert result.status == "completed" and len(touchdowns) == 1
    speed = math.sqrt(2.0 * G * 0.15)
    assert touchdowns[0].message.startswith(f"at {speed:.3f} m/s")
    assert touchdowns[0].time_s == pytest.approx(math.sqrt(2.0 * 0.15 / G), abs=1.5e-3)
    assert any(e.kind == "landed" for e in keep.events)
    assert not any(e.kind == "disarmed" for e in keep.events)  # disarm_after_landing is inf by default
    # at rest on the gear at the end: its height is the standing height (MuJoCo's soft contact sinks < 1 mm)
    end = keep.log
    assert end.position[-1, 2] == pytest.approx(touching, abs=1e-3)
    assert np.abs(end.velocity[-1]).max() < 1e-3

    _, crashed, keep = flown(fall(high))
    assert crashed.status == "crashed" and crashed.crashed and not crashed.diverged
    assert crashed.crash["reason"] == "impact_speed"
    assert crashed.crash["impact_speed_m_s"] == pytest.approx(math.sqrt(2.0 * G * 0.4), rel=1e-6)
    assert crashed.crash["time_s"] == pytest.approx(math.sqrt(2.0 * 0.4 / G), abs=1.5e-3)
    assert [e.kind for e in keep.events if e.kind in ("touchdown", "crashed")] == ["crashed"]
    assert crashed.sim_time_s == pytest.approx(crashed.crash["time_s"])


def test_a_tilted_touchdown_crashes_and_so_does_a_fall_off_the_gear() -> None:
    limit = math.degrees(read_vehicle(build_model()).landing_gear.impact_tilt_max)
    _, result, _ = flown(fall(0.3, roll=limit - 5.0))
    assert result.status == "completed"
    _, result, _ = flown(fall(0.3, roll=limit + 3.0))
    assert result.crash["reason"] == "impact_tilt" and result.crash["tilt_deg"] == pytest.approx(limit + 3.0,
                                                                                                   abs=0.5)
    _, result, _ = flown(fall(0.6, roll=180.0))  # upside down: the gear points up, a rotor meets the floor
    assert result.status == "crashed" and result.crash["reason"] in ("rotor_strike", "body_strike")


def test_a_flight_that_starts_under_the_floor_flies_through_it_until_its_gear_is_clear() -> None:
    # the thesis's scenarios start at the origin: the gear under the floor, as before there was one
    _, result, keep = flown(fall(0.0, duration=0.5))
    assert result.status == "completed" and keep.log.position[-1, 2] < -1.0
    assert not any(e.kind in ("touchdown", "crashed") for e in keep.events)


STANDING = """
duration = 2.0
[vehicle]
airframe = "x500"
[initial]
on_ground = true
position = [0.5, -0.25, 0.0]
attitude_deg = [0.0, 0.0, 30.0]
[reference]
type = "hover"
position = [0.5, -0.25, 0.0]
[controller]
type = "open_loop"
times = [0.0]
rotor_speeds = [[0.0, 0.0, 0.0, 0.0]]
"""


def test_a_vehicle_that_starts_on_the_ground_stands_at_rest_on_its_gear_motors_idle() -> None:
    simulation, result, keep = flown(STANDING)
    gear = simulation.vehicle.landing_gear
    assert simulation.initial.on_ground
    assert simulation.initial.position[:2] == (0.5, -0.25)
    assert simulation.initial.position[2] == pytest.approx(gear.standing_height(), abs=1e-3)
    assert simulation.initial.attitude[2] == pytest.approx(math.radians(30.0))
    log = keep.log
    assert result.status == "completed"
    assert [e.kind for e in keep.events if e.kind not in ("run_start", "run_end")] == []
    np.testing.assert_allclose(log.position, np.broadcast_to(log.position[0], log.position.shape), atol=1e-6)
    assert np.abs(log.velocity).max() < 1e-5
    assert np.all(log.rotor_speed == 0.0) and np.all(log.thrust_delivered == 0.0)  # idle from the first step


def test_takeoff_and_landing_scenarios() -> None:
    takeoff = load_scenario("takeoff")
    simulation, keep = build_simulation(takeoff), KeepLog()
    assert simulation.run([keep]).status == "completed"
    kinds = [e.kind for e in keep.events]
    assert "liftoff" in kinds and "touchdown" not in kinds
    assert not any("-0.000" in e.message for e in keep.events)  # a command of -1e-17 N reads 0.000
    log = keep.log
    assert log.position[-1, 2] == pytest.approx(1.5, abs=0.05)
    assert log.position[0, 2] == pytest.approx(simulation.vehicle.landing_gear.standing_height(), abs=1e-3)

    landing = load_scenario("landing")
    simulation, keep = build_simulation(landing), KeepLog()
    result = simulation.run([keep])
    assert result.status == "completed"
    events = {e.kind: e for e in keep.events}
    assert [e.kind for e in keep.events if e.kind in ("touchdown", "landed", "disarmed")] == [
        "touchdown", "landed", "disarmed"]
    assert float(events["touchdown"].message.split()[1]) < 1.0  # m/s
    assert events["disarmed"].time_s == pytest.approx(events["landed"].time_s + landing.disarm_after_landing,
                                                      abs=1.5e-3)
    log = keep.log
    after = log.time >= events["disarmed"].time_s + 0.5
    assert np.all(log.thrust_delivered[after] < 1e-3 * log.thrust_delivered.max())  # the motors coasted down
    assert log.position[-1, 2] == pytest.approx(simulation.vehicle.landing_gear.standing_height(), abs=2e-3)
    # the descent ends where the vehicle stands (no height given): nothing presses it into the floor, so nothing
    # saturates and the adaptive allocation has no error to integrate on the ground (it ran to -1.32 when the
    # descent ended at z = 0, 0.129 m below the x500's centre of mass on its gear)
    assert landing.position_reference.height == simulation.vehicle.landing_gear.standing_height()
    assert result.metrics.saturated_fraction == 0.0
    assert result.metrics.effectiveness_estimate == pytest.approx([1.0] * 4, abs=0.01)
    assert result.metrics.final_position_rms_m < 0.005


def test_a_landing_that_names_no_height_ends_standing_on_the_gear(tmp_path) -> None:
    """`land`'s height defaults to the flown vehicle's standing height (its overrides included), 0 without a floor;
    a height given is kept, and a start that is not above where the descent ends is refused naming the key."""
    def descent(extra: str = "", reference: str = "") -> object:
        text = (f'duration = 2.0\n{extra}\n[reference]\ntype = "land"\nposition = [0.0, 0.0, 1.0]\n{reference}')
        return parse_scenario(text, "descent.toml", folder=tmp_path).position_reference

    gear = read_vehicle(build_model()).landing_gear
    assert descent().height == gear.standing_height() > 0.1
    assert descent("[simulation]\nfloor = false\n").height == 0.0
    assert descent(reference="height = -0.2\n").height == -0.2
    assert descent("[vehicle]\nairframe = \"x500\"\n").height == pytest.approx(0.129, abs=1e-3)
    with pytest.raises(ScenarioError, match=r"descent.toml: reference.position: .*not above where the descent ends"):
        parse_scenario('duration = 2.0\n[reference]\ntype = "land"\nposition = [0.0, 0.0, 0.1]\n', "descent.toml")


def test_away_from_the_floor_the_contact_model_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    """A low hover (the twin model steps it: near the floor) equals its flight with contact on at every step; and a
    landing needs the twin (without it the gear would sink through the floor)."""
    text = fall(0.5, duration=0.6).replace("thrusts = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]",
                                           "thrusts = [[3.2, 3.2, 3.2, 3.2, 3.2, 3.2]]")
    scenario = parse_scenario(text, "low.toml")

    def logged() -> np.ndarray:
        keep = KeepLog()
        build_simulation(scenario).run([keep])
        return keep.log.data

    normal = logged()
    original_bind = BatchFlight._bind

    def always_contact(self) -> None:
        original_bind(self)
        self.free_model = self.contact_model

    monkeypatch.setattr(BatchFlight, "_bind", always_contact)
    assert np.array_equal(logged(), normal, equal_nan=True)

    def never_contact(self) -> None:
        original_bind(self)
        self.contact_model = self.free_model

    assert flown(fall(0.3))[1].status == "completed"
    monkeypatch.setattr(BatchFlight, "_bind", never_contact)
    _, result, _ = flown(fall(0.3))
    assert result.status == "crashed" and result.crash["reason"] in ("body_strike", "rotor_strike")


def test_a_batch_with_crashes_and_landings_equals_each_vehicle_alone() -> None:
    texts = [fall(z, roll) for z in (0.3, 0.45, 0.7) for roll in (0.0, 20.0, 40.0)]
    scenarios = [parse_scenario(t, f"fall{i}.toml") for i, t in enumerate(texts)]
    alone = []
    for scenario in scenarios:
        keep = KeepLog()
        alone.append((build_simulation(scenario).run([keep]), keep.log.data))
    model = build_simulation(scenarios[0]).model
    simulations = [build_simulation(s, model) for s in scenarios] * 2  # 18 vehicles: two blocks of MuJoCo's pool
    keeps = [KeepLog() for _ in simulations]
    results = BatchFlight(simulations, threads=2).run([[k] for k in keeps])
    statuses = {r.status for r, _ in alone}
    assert statuses == {"completed", "crashed"}
    for v, (result, keep) in enumerate(zip(results, keeps, strict=True)):
        expected, data = alone[v % len(scenarios)]
        assert result.status == expected.status and result.crash == expected.crash
        assert np.array_equal(keep.log.data, data, equal_nan=True)


GEAR = """
[body]
mass = 2.0
inertia = [0.02, 0.02, 0.04]
[ring]
count = 4
radius = 0.25
spin = ["ccw", "cw"]
first_angle_deg = 45.0
[landing_gear]
{gear}
"""


@pytest.mark.parametrize("gear, key, words", [
    ("feet = [[0.1, 0.1, 0.05], [-0.1, 0.1, -0.1], [0.0, -0.1, -0.1]]", "landing_gear.feet[0]",
     "not below the centre of mass"),
    ("feet = [[2.0, 0.0, -0.1], [-0.1, 0.1, -0.1], [-0.1, -0.1, -0.1]]", "landing_gear.feet[0]",
     "outside the vehicle"),
    ("feet = [[0.1, 0.0, -0.1], [-0.1, 0.0, -0.1]]", "landing_gear.feet", "at least three"),
    ("feet = [[0.1, 0.1, -0.1], [0.2, 0.1, -0.1], [0.1, 0.2, -0.1]]", "landing_gear.feet", "tip over"),
    ("impact_speed_max = 0.0", "landing_gear.impact_speed_max", "in (0, 1000]"),
    ("impact_speed_max = -1.0", "landing_gear.impact_speed_max", "in (0, 1000]"),
    ("impact_tilt_max_deg = 0.0", "landing_gear.impact_tilt_max_deg", "in (0, 90]"),
    ("foot_radius = 0.0", "landing_gear.foot_radius", "in [0.001, 10]"),
    ("foot_radius = 1e-9", "landing_gear.foot_radius", "in [0.001, 10]"),
    # the default feet sized by the vehicle, made unfit by the radius the table gives: that key is named
    ("foot_radius = 5.0", "landing_gear.foot_radius", "makes the default gear's feet unfit: feet[0]: "),
    ("wheels = 3", "landing_gear.wheels", "unknown key"),
    # hubs 5 cm below the centre of mass, feet whose soles are 4.25 cm below it: it would stand on its propellers
    ("feet = [[0.1, 0.1, -0.03], [-0.1, 0.1, -0.03], [0.0, -0.1, -0.03]]\n[ring.extra]", "landing_gear.feet",
     "propeller disc reaches 0.05 m below the centre of mass, the feet only 0.0425 m"),
])
def test_a_bad_landing_gear_is_one_line_naming_the_key(gear: str, key: str, words: str) -> None:
    text = GEAR.format(gear=gear.removesuffix("\n[ring.extra]"))
    if gear.endswith("[ring.extra]"):
        text = text.replace("first_angle_deg = 45.0", "first_angle_deg = 45.0\nheight = -0.05")
    with pytest.raises(ScenarioError) as error:
        parse_airframe(text, "gear.toml")
    message = str(error.value)
    assert message.startswith(f"gear.toml: {key}: ") and words in message and "\n" not in message


def test_a_gear_is_checked_again_against_rotors_an_override_moves() -> None:
    """Feet 0.3 m out fit arms of 0.25 m; after `arm_length = 0.1` they are outside the vehicle: refused naming
    the override. The default gear follows the override instead (and so stays fit)."""
    wide = parse_airframe(GEAR.format(gear="feet = [[0.2, 0.2, -0.1], [-0.2, 0.2, -0.1], [0.0, -0.25, -0.1]]"),
                          "wide.toml")
    with pytest.raises(VehicleError) as error:
        apply_overrides(wide, VehicleOverrides(arm_length=0.1))
    assert error.value.key == "arm_length" and "landing_gear.feet[0]: [0.2, 0.2, -0.1] m is outside" in str(
        error.value)
    assert apply_overrides(wide, VehicleOverrides(arm_length=0.3)).rotors[0].position != wide.rotors[0].position
    default = parse_airframe(GEAR.format(gear=""), "default.toml")
    apply_overrides(default, VehicleOverrides(arm_length=0.1)).gear()


def test_a_vehicle_without_gear_flies_through_the_floor() -> None:
    airframe = parse_airframe(GEAR.format(gear="feet = []"), "gear.toml")
    assert airframe.gear() is None
    model = build_model(VehicleOverrides(), airframe)
    assert read_vehicle(model).landing_gear is None and model.npair == 0


@pytest.mark.parametrize("initial, key, words", [
    ("position = [0.0, 0.0, 1.0]", "initial.position", "above the floor"),
    ("position = [0.0, 0.0, -0.5]", "initial.position", "below the floor"),
    ("velocity = [0.0, 0.0, 1.0]", "initial.velocity", "must be zero"),
    ("angular_velocity = [0.1, 0.0, 0.0]", "initial.angular_velocity", "must be zero"),
    ("attitude_deg = [5.0, 0.0, 0.0]", "initial.attitude_deg", "roll and pitch must be 0"),
])
def test_on_ground_with_a_height_or_a_motion_is_refused(initial: str, key: str, words: str, tmp_path,
                                                        capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(f"duration = 1.0\n[initial]\non_ground = true\n{initial}\n[reference]\ntype = \"hover\"\n")
    assert main(["run", str(path), "--no-record"]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f"hexarotor: {path}: {key}: ") and words in error and error.count("\n") == 1


def test_on_ground_needs_a_gear(tmp_path) -> None:
    (tmp_path / "none.toml").write_text(GEAR.format(gear="feet = []"))
    with pytest.raises(ScenarioError, match=r"initial\.on_ground: the airframe .*none\.toml has no landing gear"):
        parse_scenario('duration = 1.0\n[vehicle]\nairframe = "none.toml"\n[initial]\non_ground = true\n'
                       '[reference]\ntype = "hover"\n', "s.toml", folder=tmp_path)


def test_a_crash_exits_3_with_the_crash_in_the_summary(tmp_path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "drop.toml"
    path.write_text(fall(1.0))
    summary = tmp_path / "summary.json"
    assert main(["run", str(path), "--no-record", "--summary", str(summary)]) == 3
    document = json.loads(summary.read_text())
    assert document["status"] == "crashed" and document["crashed"] and not document["diverged"]
    crash = document["crash"]
    assert crash["reason"] == "impact_speed" and crash["impact_speed_m_s"] > 3.0 and crash["tilt_deg"] == 0.0
    assert any(e["kind"] == "crashed" for e in document["events"])
    assert "crashed" in capsys.readouterr().out


def test_the_ground_rows_are_laid_out_without_overlap() -> None:
    gear = read_vehicle(build_model()).landing_gear
    row = ground_stage.ground_row(gear, np.zeros((6, 3)), np.array([0.0, 0.0, 1.0]), np.eye(3), math.inf)
    assert row.size == ground_stage.row_size(gear.count, 6)
    assert int(row[ground_stage.G_HUBS]) == ground_stage.G_POINTS + 3 * gear.count
    assert row[ground_stage.G_STATE] == ground_stage.AIRBORNE
    np.testing.assert_array_equal(row[ground_stage.G_POINTS:int(row[ground_stage.G_HUBS])], gear.feet.ravel())


def test_a_campaign_counts_crashes_as_their_own_outcome(tmp_path) -> None:
    """A hover 1 m over the floor where three rotors fail at once: the vehicle falls and crashes (not a divergence
    40 m later); statistics.json and report.md count it under `crashed`, and `lost` is diverged or crashed."""
    (tmp_path / "base.toml").write_text('duration = 2.5\n[initial]\nposition = [0.0, 0.0, 1.0]\n'
                                        '[reference]\ntype = "hover"\nposition = [0.0, 0.0, 1.0]\n')
    (tmp_path / "falls.toml").write_text('base = "base.toml"\nallocations = ["nominal"]\nruns = 3\nseed = 1\n'
                                         '[faults]\ncount = 3\neffectiveness = [0.0, 0.05]\nstart = 0.5\n')
    out = tmp_path / "out"
    assert main(["campaign", str(tmp_path / "falls.toml"), "--workers", "1", "--out", str(out)]) == 0
    stats = json.loads((out / "statistics.json").read_text())
    group = stats["cells"][0]["allocations"]["nominal"]["all"]
    assert group["crashed"]["value"] == 1.0 and group["diverged"]["value"] == 0.0
    assert group["lost"]["value"] == 1.0 and group["crashed"]["n"] == 3
    assert "| crashed |" in (out / "report.md").read_text()
    # each row says how its flight crashed, as the flight's own result does (null / "" for a flight that did not)
    import pyarrow.parquet as pq

    from hexarotor.campaign.load import load_campaign
    from hexarotor.campaign.runs import run, scenario

    rows = pq.read_table(next((out / "shards").glob("*.parquet"))).to_pylist()
    campaign = load_campaign(str(tmp_path / "falls.toml"))
    for row in rows:
        result = build_simulation(scenario(campaign, run(campaign, row["run"]), "nominal")).run()
        if result.crash is None:
            assert row["crash_reason"] == "" and row["crash_time_s"] is None
            continue
        assert row["status"] == "crashed" and row["crash_reason"] == result.crash["reason"]
        assert row["crash_time_s"] == result.crash["time_s"] > 0.5
        assert row["crash_impact_speed_m_s"] == result.crash["impact_speed_m_s"] > 0.0
        assert row["crash_tilt_deg"] == result.crash["tilt_deg"]


def test_campaign_statistics_of_crashes_with_a_known_answer() -> None:
    from hexarotor.campaign.statistics import statistics

    statuses = {"a": ["completed", "crashed", "diverged", "crashed"], "b": ["crashed", "completed", "completed",
                                                                           "crashed"]}
    columns: dict[str, list] = {k: [] for k in ("run", "cell", "allocation", "status", "hover_feasible",
                                                "peak_feasible", "recovery_time_s", "saturated_fraction",
                                                "post_fault_position_rms_m", "post_fault_position_max_m")}
    for allocation in ("a", "b"):
        for run in range(4):
            for key, value in (("run", run), ("cell", 0), ("allocation", allocation),
                               ("status", statuses[allocation][run]), ("hover_feasible", True),
                               ("peak_feasible", True), ("recovery_time_s", None), ("saturated_fraction", 0.0),
                               ("post_fault_position_rms_m", 1e-3), ("post_fault_position_max_m", 2e-3)):
                columns[key].append(value)
    cell = statistics(columns, ["a", "b"])["cells"][0]
    a = cell["allocations"]["a"]["all"]
    assert (a["crashed"]["value"], a["diverged"]["value"], a["lost"]["value"]) == (0.5, 0.25, 0.75)
    pair = cell["paired"]["a vs b"]
    assert pair["a_lost_b_completed"] == [1, 2] and pair["b_lost_a_completed"] == [0]
    assert pair["a_diverged_b_completed"] == [2]
    # a beats b: run 0 (b crashed) 1, run 1 (a crashed) 0, run 2 (a diverged) 0, run 3 (both crashed) ½
    assert pair["a_beats_b"]["value"] == 1.5 / 4


def test_at_a_coarse_control_rate_the_gear_still_meets_the_floor_not_goes_into_it(tmp_path) -> None:
    """At 10 Hz a vehicle falling from 1 m moves 0.34 m between the last two decisions of the ground stage before it
    lands: contact detection must be on before the feet arrive (the near-floor band grows with the speed), or they
    pass into the floor and the body strikes it. With a gear that survives 10 m/s, the 4.3 m/s touchdown is survived,
    at √(2 g h), and at no logged step are the feet more than 5 cm into the floor (MuJoCo's soft contact under such an
    impact)."""
    table = (Path(__file__).parent.parent / "models" / "airframes" / "thesis_hexarotor.toml").read_text()
    (tmp_path / "hard.toml").write_text(table + "\n[landing_gear]\nimpact_speed_max = 10.0\n")
    gear = read_vehicle(build_model(VehicleOverrides(), load_airframe(str(tmp_path / "hard.toml")))).landing_gear
    height = gear.standing_height() + 0.95
    text = fall(height, duration=1.5).replace("[vehicle]", '[vehicle]\nairframe = "hard.toml"') + (
        "[simulation]\ncontrol_rate = 10.0\n")
    simulation = build_simulation(parse_scenario(text, "coarse.toml", folder=tmp_path))
    keep = KeepLog()
    result = simulation.run([keep])
    assert result.status == "completed", result.crash
    log = keep.log
    lowest = []
    for position, attitude in zip(log.position, log.attitude, strict=True):
        rotation, quaternion = np.empty(9), np.empty(4)
        mujoco.mju_euler2Quat(quaternion, attitude[::-1].copy(), "zyx")
        mujoco.mju_quat2Mat(rotation, quaternion)
        lowest.append(position[2] + np.min(gear.feet @ rotation.reshape(3, 3)[2]) - gear.foot_radius)
    assert min(lowest) > -0.05
    touchdown = next(e for e in keep.events if e.kind == "touchdown")
    assert touchdown.message.startswith(f"at {math.sqrt(2.0 * G * 0.95):.3f} m/s")
