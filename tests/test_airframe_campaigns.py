"""Campaigns over airframes: the six-rotor random stream is the one published before airframes had N, an eight-rotor
campaign draws its faults over eight rotors, a sweep of vehicle.airframe groups its flights by airframe with one
effectiveness column per rotor of the largest, --vehicle replaces the base's airframe; and the engine reports the
events it could not store instead of dropping them."""

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import scenario_from

from hexarotor.campaign.load import load_campaign
from hexarotor.campaign.runs import run, scenario_text
from hexarotor.campaign.shards import InProcess, fly_campaign, prepare_folder, read_rows
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import parse_scenario
from hexarotor.scenario.schema import ScenarioError

#: Runs of scenarios/campaigns/allocators.toml as commit aae497d (before airframes) drew them.
PUBLISHED = {
    0: ((2, 4, 6), (0.9323040963924061, 0.0, 0.549798), 13.642669636715631, 0.0),
    1: ((3, 5, 6), (0.8872326842934264, 0.39296, 0.612872), 13.242950173885266, 1.0),
    3: ((3,), (0.7170996077179168,), 8.09605491950422, 0.0),
    299: ((1, 3, 6), (0.31563428178444425, 0.37263, 0.40132), 12.877829250654223, 0.0),
}


def test_the_six_rotor_stream_is_the_published_one() -> None:
    campaign = load_campaign("allocators")
    for index, (rotors, effectiveness, start, ramp) in PUBLISHED.items():
        fault = run(campaign, index).fault
        assert fault.rotors == rotors and fault.start == start and fault.ramp == ramp
        assert fault.effectiveness[0] == effectiveness[0]
        np.testing.assert_allclose(fault.effectiveness, effectiveness, atol=1e-6)


BASE = """
name = "base"
duration = 0.6
[vehicle]
airframe = "{airframe}"
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
"""
CAMPAIGN = """
name = "octo"
base = "base.toml"
allocations = ["nominal", "oracle"]
runs = {runs}
seed = 3
shard_size = 4
[faults]
count = [1, 2]
effectiveness = [0.3, 1.0]
start = [0.1, 0.3]
"""


def write(folder: Path, airframe: str = "tilted_octorotor", runs: int = 40, extra: str = "") -> Path:
    (folder / "base.toml").write_text(BASE.format(airframe=airframe))
    path = folder / "octo.toml"
    path.write_text(CAMPAIGN.format(runs=runs) + extra)
    return path


def test_an_eight_rotor_campaign_draws_over_eight_rotors(tmp_path: Path) -> None:
    campaign = load_campaign(str(write(tmp_path)))
    faults = [run(campaign, i).fault for i in range(campaign.total_runs)]
    named = {r for f in faults for r in f.rotors}
    assert named == set(range(1, 9))  # rotors 7 and 8 fail too
    assert all(run(campaign, i).rotor_count == 8 for i in range(3))
    # A run prints as a scenario that parses on its own, with its airframe named
    text = scenario_text(campaign, 5)
    assert 'airframe = "tilted_octorotor"' in text
    assert parse_scenario(text, "run 5").rotor_count == 8


@pytest.mark.slow
def test_a_sweep_of_airframes_flies_each_with_its_own_rotor_count(tmp_path: Path) -> None:
    path = write(tmp_path, runs=2, extra='[[sweep]]\nkey = "vehicle.airframe"\nvalues = ["thesis_hexarotor", '
                                         '"reversible_octorotor"]\n')
    campaign = load_campaign(str(path))
    assert [run(campaign, i).rotor_count for i in range(4)] == [6, 8, 6, 8]
    folder, manifest = prepare_folder(campaign, tmp_path / "out", None)
    fly_campaign(campaign, folder, manifest, InProcess())
    rows = read_rows(folder).to_pydict()
    assert rows["sweep.vehicle.airframe"] == ["thesis_hexarotor"] * 2 + ["reversible_octorotor"] * 2 + [
        "thesis_hexarotor"] * 2 + ["reversible_octorotor"] * 2
    assert set(rows["status"]) == {"completed"}
    for i, airframe in enumerate(rows["sweep.vehicle.airframe"]):
        sevenths = rows["effectiveness_7"][i]
        assert math.isnan(sevenths) if airframe == "thesis_hexarotor" else 0.0 <= sevenths <= 1.0


def test_vehicle_replaces_the_base_airframe_and_a_bad_fault_rotor_names_n(tmp_path: Path) -> None:
    path = write(tmp_path, airframe="thesis_hexarotor", runs=4)
    campaign = load_campaign(str(path), vehicle="tilted_octorotor")
    assert run(campaign, 0).rotor_count == 8 and 'airframe = "tilted_octorotor"' in scenario_text(campaign, 0)
    too_many = CAMPAIGN.format(runs=2).replace("count = [1, 2]", "rotors = [[7]]")
    (tmp_path / "octo.toml").write_text(too_many)
    with pytest.raises(ScenarioError, match=r"rotors\[0\]\[0\]: must be a rotor number 1 to 6 \(the vehicle has 6"):
        load_campaign(str(tmp_path / "octo.toml"))
    assert run(load_campaign(str(tmp_path / "octo.toml"), vehicle="tilted_octorotor"), 0).fault.rotors == (7,)
    with pytest.raises(ScenarioError, match=r"sweeps vehicle\.airframe"):
        load_campaign(str(write(tmp_path, runs=2, extra='[[sweep]]\nkey = "vehicle.airframe"\nvalues = '
                                                       '["thesis_hexarotor"]\n')), vehicle="tilted_octorotor")


def test_events_that_do_not_fit_are_reported_not_dropped(monkeypatch: pytest.MonkeyPatch) -> None:
    """With room for one event a step, the step at which several rotors saturate at once must say how many it
    could not store."""
    import hexarotor.engine.flight as flight

    monkeypatch.setattr(flight, "event_capacity", lambda rotors: 1)
    text = ('duration = 0.2\n[reference]\ntype = "hover"\nposition = [0.0, 0.0, 3.0]\n[allocation]\n'
            'type = "nominal"\n')  # a 3 m climb from rest: every rotor saturates in the first step
    result = build_simulation(scenario_from(text)).run()
    dropped = [e for e in result.events if e.kind == "events_dropped"]
    assert dropped and dropped[0].time_s == 0.0 and "did not fit" in dropped[0].message
