"""Fault campaigns: a run is a pure function of (file, seed, i) and replays bit for bit with `hexarotor run`; the
results do not depend on the executor, the worker count or the shards; an interrupted campaign resumes to the
same statistics; the statistics recompute from the Parquet rows; bad files are one-line errors."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from hexarotor.campaign.load import load_campaign, parse_campaign
from hexarotor.campaign.report import table as report_table
from hexarotor.campaign.runs import run, scenario_text
from hexarotor.campaign.shards import (
    Executor,
    InProcess,
    LocalProcesses,
    fly_campaign,
    prepare_folder,
    read_manifest,
    read_rows,
    write_shard,
)
from hexarotor.campaign.statistics import statistics
from hexarotor.cli.campaign import program
from hexarotor.cli.main import main
from hexarotor.scenario.schema import ScenarioError

# A small, fast campaign: 1 s hovers at a set point the vehicle starts at, a rotor failing at 0.3 s.
BASE = """
name = "base"
duration = 1.0
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
gain = 0.1
"""
CAMPAIGN = """
name = "small"
base = "base.toml"
allocations = ["nominal", "adaptive"]
runs = 6
seed = 11
shard_size = 2

[faults]
count = [1, 2]
effectiveness = [0.1, 1.0]
start = [0.2, 0.4]
total_loss_probability = 0.2
"""
TIMING = ("wall_time_s",)


def write(folder: Path, text: str = CAMPAIGN, base: str = BASE) -> Path:
    (folder / "base.toml").write_text(base)
    path = folder / "small.toml"
    path.write_text(text)
    return path


def fly(path: Path, out: Path, executor: Executor | None = None) -> dict:
    campaign = load_campaign(str(path))
    folder, manifest = prepare_folder(campaign, out, None)
    fly_campaign(campaign, folder, manifest, executor or InProcess())
    return rows_of(folder)


def rows_of(folder: Path) -> dict:
    columns = read_rows(folder).to_pydict()
    return {k: v for k, v in columns.items() if k not in TIMING}


def test_a_run_is_a_pure_function_of_file_seed_and_index(tmp_path: Path) -> None:
    campaign = load_campaign(str(write(tmp_path)))
    assert run(campaign, 4) == run(campaign.with_runs(100), 4)  # more runs do not change earlier ones
    other_seed = parse_campaign(CAMPAIGN.replace("seed = 11", "seed = 12"), "x", folder=tmp_path)
    assert run(other_seed, 4) != run(campaign, 4)
    swept = parse_campaign(CAMPAIGN + '[[sweep]]\nkey = "allocation.gain"\nvalues = [0.1, 0.2, 0.3]\n', "x",
                           folder=tmp_path)
    assert len(swept.cells) == 3 and swept.total_runs == 18
    assert run(swept, 3).fault == run(swept, 4).fault == run(swept, 5).fault == run(campaign, 1).fault  # sample 1
    assert [run(swept, i).sweep for i in (3, 4, 5)] == [(("allocation.gain", g),) for g in (0.1, 0.2, 0.3)]
    for i in range(50):
        fault = run(campaign.with_runs(50), i).fault
        assert len(fault.rotors) in (1, 2) and len(set(fault.rotors)) == len(fault.rotors)
        assert all(v == 0.0 or 0.1 <= v <= 1.0 for v in fault.effectiveness)
        assert 0.2 <= fault.start <= 0.4 and fault.ramp == 0.0 and math.isinf(fault.duration)


def test_replay_of_a_sampled_run_equals_its_campaign_row(tmp_path: Path) -> None:
    rows = fly(write(tmp_path), tmp_path / "out")
    for index, allocation in ((3, "adaptive"), (4, "nominal")):
        printed = tmp_path / f"run{index}.toml"
        assert main(["campaign", str(tmp_path / "small.toml"), "--scenario", str(index)]) == 0
        printed.write_text(scenario_text(load_campaign(str(tmp_path / "small.toml")), index))
        summary = tmp_path / f"run{index}-{allocation}.json"
        code = main(["run", str(printed), "--allocation", allocation, "--summary", str(summary), "--no-record"])
        assert code in (0, 3)
        metrics = json.loads(summary.read_text())["metrics"]
        row = next(i for i in range(len(rows["run"])) if rows["run"][i] == index
                   and rows["allocation"][i] == allocation)
        for name in ("position_rms_m", "post_fault_position_rms_m", "post_fault_position_max_m", "max_thrust_n",
                     "saturated_fraction", "recovery_time_s", "final_position_rms_m"):
            assert metrics[name] == rows[name][row], name  # bit for bit


@pytest.mark.slow
def test_a_campaign_sweeping_the_controller_replays_run_for_run(tmp_path: Path) -> None:
    """Backstepping and the geometric controller log different error columns, so they fly in separate batches; one
    allocation means batches of one, which fly their faults through the shared model's gains. Every row must still
    be its run's own flight (a model left with the last fault's gains once gave the next flights a wrong B)."""
    text = CAMPAIGN.replace('allocations = ["nominal", "adaptive"]', 'allocations = ["adaptive"]').replace(
        "runs = 6", "runs = 2") + '[[sweep]]\nkey = "controller.type"\nvalues = ["backstepping", "geometric"]\n'
    rows = fly(write(tmp_path, text), tmp_path / "out")
    campaign = load_campaign(str(tmp_path / "small.toml"))
    assert rows["sweep.controller.type"] == ["backstepping", "geometric"] * 2
    for index in range(4):
        printed = tmp_path / f"run{index}.toml"
        printed.write_text(scenario_text(campaign, index))
        summary = tmp_path / f"run{index}.json"
        assert main(["run", str(printed), "--summary", str(summary), "--no-record"]) in (0, 3)
        flown = json.loads(summary.read_text())
        assert flown["controller"] == rows["sweep.controller.type"][index]
        assert flown["metrics"]["post_fault_position_rms_m"] == rows["post_fault_position_rms_m"][index]


@pytest.mark.slow
def test_a_flight_gives_the_model_back_as_it_was() -> None:
    from hexarotor.scenario.build import build_model_for, build_simulation
    from hexarotor.scenario.parse import load_scenario

    scenario = load_scenario("stuck_rotor").with_duration(13.0)  # a stuck rotor: Λ and offsets both change
    model = build_model_for(scenario)
    gains, biases = model.actuator_gainprm.copy(), model.actuator_biasprm.copy()
    build_simulation(scenario, model).run()
    np.testing.assert_array_equal(model.actuator_gainprm, gains)
    np.testing.assert_array_equal(model.actuator_biasprm, biases)


def test_results_do_not_depend_on_executor_workers_or_shards(tmp_path: Path) -> None:
    path = write(tmp_path)
    reference = fly(path, tmp_path / "one")
    resharded = write(tmp_path / "x" if (tmp_path / "x").mkdir() is None else tmp_path,
                      CAMPAIGN.replace("shard_size = 2", "shard_size = 5"))
    assert fly(resharded, tmp_path / "five") == reference
    assert fly(path, tmp_path / "pool", LocalProcesses(2)) == reference  # forked (on Linux)
    assert fly(path, tmp_path / "spawned", LocalProcesses(2, start="spawn")) == reference
    # Shards flown together, in batches on MuJoCo's threads: one batch of all, batches of two shards (8 flights of
    # 12: 3 batches), worker processes of two threads each, and a batch for each of two workers.
    assert fly(path, tmp_path / "batch", InProcess(2, 256)) == reference
    assert fly(path, tmp_path / "batches", InProcess(2, 8)) == reference
    assert fly(path, tmp_path / "threads", LocalProcesses(2, threads=2)) == reference
    assert fly(path, tmp_path / "worker-batches", LocalProcesses(2, flights=256)) == reference  # a batch a worker


def test_progress_moves_during_a_batch_and_never_back(monkeypatch: pytest.MonkeyPatch) -> None:
    import io
    import itertools

    import hexarotor.campaign.shards as shards

    clock = itertools.count(0.0, 11.0)  # every look at the clock 11 s later: every call prints its line
    monkeypatch.setattr(shards.time, "perf_counter", lambda: next(clock))
    stream = io.StringIO()
    progress = shards.Progress(10, stream=stream)
    progress.flying(2.5)
    progress.flying(6.0)  # the batch in flight, 6 runs' worth flown
    progress.add(4)  # then its shards are written one by one: the line stays at 6
    progress.add(6)
    assert [line.split(" runs")[0] for line in stream.getvalue().splitlines()] == [
        "campaign: 2/10", "campaign: 6/10", "campaign: 6/10", "campaign: 10/10"]


def test_shards_are_grouped_into_even_batches_in_order(tmp_path: Path) -> None:
    from hexarotor.campaign.shards import batches, shard_ranges

    campaign = load_campaign(str(write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 25"))))  # 13 shards of 2
    shards = dict(enumerate(shard_ranges(campaign)))
    assert [list(b) for b in batches(campaign, shards, 20)] == [list(range(0, 5)), list(range(5, 9)),
                                                                list(range(9, 13))]  # 50 flights: 3 batches
    assert [list(b) for b in batches(campaign, shards, 1000)] == [list(range(13))]
    assert [list(b) for b in batches(campaign, shards, 1)] == [[i] for i in range(13)]  # a shard is never split
    assert [list(b) for b in batches(campaign, {i: shards[i] for i in (2, 7, 12)}, 4)] == [[2], [7], [12]]
    assert batches(campaign, {}, 256) == []


def test_a_local_dask_cluster_gives_the_local_results(tmp_path: Path) -> None:
    from distributed import LocalCluster

    from hexarotor.campaign.shards import DaskCluster

    path = write(tmp_path)
    reference = fly(path, tmp_path / "local")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert fly(path, tmp_path / "dask", DaskCluster(cluster.scheduler_address)) == reference


class StopsAfter(InProcess):
    """Flies `shards` shards, then is interrupted (as by Ctrl-C)."""

    def __init__(self, shards: int) -> None:
        super().__init__()
        self.shards = shards

    def results(self, campaign, shards):
        for count, item in enumerate(super().results(campaign, shards)):
            if count == self.shards:
                raise KeyboardInterrupt
            yield item


def test_an_interrupted_campaign_resumes_to_the_uninterrupted_statistics(tmp_path: Path) -> None:
    path = write(tmp_path)
    campaign = load_campaign(str(path))
    whole = fly(path, tmp_path / "whole")
    folder, manifest = prepare_folder(campaign, tmp_path / "cut", None)
    with pytest.raises(KeyboardInterrupt):
        fly_campaign(campaign, folder, manifest, StopsAfter(1))
    assert read_manifest(folder)["done"] == [0]  # the shard in flight is lost, the finished one kept
    folder, manifest = prepare_folder(campaign, None, folder)
    fly_campaign(campaign, folder, manifest, InProcess())
    assert read_manifest(folder)["complete"]
    assert rows_of(folder) == whole
    assert statistics(read_rows(folder), ["nominal", "adaptive"]) == statistics(
        read_rows(tmp_path / "whole"), ["nominal", "adaptive"])


def test_ctrl_c_keeps_finished_shards_and_resume_finishes(tmp_path: Path) -> None:
    import shlex

    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 12").replace("shard_size = 2", "shard_size = 1"))
    command = [sys.executable, "-m", "hexarotor", "campaign", str(path), "--workers", "1", "--batch-size", "2"]
    cut = tmp_path / "cut here"  # a folder name the printed command must quote
    process = subprocess.Popen([*command, "--out", str(cut)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    shards = cut / "shards"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(shards.glob("*.parquet"))) < 2:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "Traceback" not in err
    done = read_manifest(cut)["done"]
    assert 2 <= len(done) < 12
    # The command it prints, copied as it is, finishes the campaign.
    printed = err.rstrip("\n").rsplit("\n", 1)[1].strip()
    assert printed == f"{program()} campaign --resume {shlex.quote(str(cut))}", err
    finished = subprocess.run([*shlex.split(printed), "--workers", "1"], capture_output=True, text=True, cwd=tmp_path,
                              timeout=300)
    assert finished.returncode == 0, finished.stderr
    # its wall time and rate are of both runs of the command, and it says so (the uninterrupted one does not)
    assert "(of flying, in all 2 runs of the command on this folder)" in finished.stdout, finished.stdout
    whole = subprocess.run([*command, "--out", str(tmp_path / "whole")], capture_output=True, text=True,
                           cwd=tmp_path, timeout=300)
    assert whole.returncode == 0, whole.stderr
    assert "in all" not in whole.stdout and "runs of the command" not in whole.stdout
    # and every shard has one schema (a column null in one shard is a float column), so the folder is one table
    import pyarrow.parquet as pq

    assert pq.read_table(cut / "shards").num_rows == pq.read_table(tmp_path / "whole" / "shards").num_rows > 0
    assert json.loads((cut / "statistics.json").read_text()) == json.loads(
        (tmp_path / "whole" / "statistics.json").read_text())
    for name in ("report.md", "post_fault_rms_cdf.png", "error_vs_weakest_rotor.png",
                 "survival_and_error_vs_severity.png"):
        assert (tmp_path / "whole" / name).stat().st_size > 0


def wilson_by_hand(k: float, n: int) -> tuple[float, float]:
    z = 1.959963984540054
    p = k / n
    centre = (2 * n * p + z * z) / (2 * (n + z * z))
    spread = z * math.sqrt(z * z + 4 * n * p * (1 - p)) / (2 * (n + z * z))
    return centre - spread, centre + spread


def test_statistics_recompute_from_the_parquet_rows(tmp_path: Path) -> None:
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 10"))
    fly(path, tmp_path / "out")
    tables = [pq.read_table(p).to_pylist() for p in sorted((tmp_path / "out" / "shards").glob("*.parquet"))]
    rows = [r for t in tables for r in t]
    stats = statistics(read_rows(tmp_path / "out"), ["nominal", "adaptive"])
    cell = stats["cells"][0]
    for allocation in ("nominal", "adaptive"):
        mine = [r for r in rows if r["allocation"] == allocation]
        diverged = sum(r["status"] == "diverged" for r in mine)
        got = cell["allocations"][allocation]["all"]
        assert got["flights"] == len(mine) == 10
        assert got["diverged"]["value"] == diverged / len(mine)
        low, high = wilson_by_hand(diverged, len(mine))
        assert got["diverged"]["low"] == pytest.approx(max(0.0, low), abs=1e-12)
        assert got["diverged"]["high"] == pytest.approx(min(1.0, high), abs=1e-12)
        completed = sorted(r["post_fault_position_rms_m"] for r in mine if r["status"] == "completed")
        assert got["post_fault_rms_m"]["p50"]["value"] == pytest.approx(float(np.median(completed)), rel=1e-15)
        feasible = [r for r in mine if r["hover_feasible"] and r["peak_feasible"]]
        assert cell["allocations"][allocation]["feasible"]["flights"] == len(feasible)
    nominal = {r["run"]: r for r in rows if r["allocation"] == "nominal"}
    wins = 0.0
    for r in rows:
        if r["allocation"] != "adaptive":
            continue
        a, b = r, nominal[r["run"]]
        a_bad, b_bad = a["status"] != "completed", b["status"] != "completed"
        wins += 0.5 if a_bad and b_bad else 1.0 if b_bad else 0.0 if a_bad else float(
            a["post_fault_position_rms_m"] < b["post_fault_position_rms_m"])
    assert cell["paired"]["nominal vs adaptive"]["a_beats_b"]["value"] == pytest.approx(1.0 - wins / 10)


@pytest.mark.parametrize(("change", "message"), [
    ("runs = 6", "small.toml: runs: missing"),
    ('allocations = ["nominal", "adaptive"]', None),
    ("[faults]", "small.toml: faults.effectiveness: must be a number (fixed), [low, high] (uniform) or {choice"),
    ("", "small.toml: faults.colour: unknown key"),
    ("", "small.toml: base: "),
    ("", "small.toml: sweep[1].key: list the allocations in `allocations` instead"),
    ("", "small.toml: run 1 (allocation.gain = -1.0, nominal): allocation.gain: -1.0 is out of range"),
    ("", "small.toml: allocations[1]: unknown allocation 'magic'"),
    ("", "small.toml: run 1 (model_error.tilt_error_deg = 43.0, nominal): model_error.tilt_error_deg: the believed "
         "vehicle: must be a number in [0, 90) deg (rotor 1's tilt), got 90.0"),
    ("", "small.toml: sweep[1].values: mixes single values and lists; write every value the same way"),
    ("", "small.toml: sweep[1].key: the campaign seeds every sample from its own `seed`; change that instead"),
    ("", "small.toml: faults.start: 1.0 s is after the flights' last control step (0.999 s): such a run would fly "
         "no fault"),
])
def test_bad_campaign_files_are_one_line_errors(tmp_path: Path, change: str, message: str | None,
                                                capsys: pytest.CaptureFixture) -> None:
    text = CAMPAIGN
    if message and "runs: missing" in message:
        text = text.replace(change, "")
    elif message and "faults.effectiveness" in message:
        text = text.replace("effectiveness = [0.1, 1.0]", 'effectiveness = "high"')
    elif message and "colour" in message:
        text += "colour = 1\n"
    elif message and message.endswith("base: "):
        text = text.replace('base = "base.toml"', 'base = "nowhere.toml"')
    elif message and "seeds every sample" in message:
        text += '[[sweep]]\nkey = "simulation.seed"\nvalues = [1, 2]\n'
    elif message and "sweep[1].key" in message:
        text += '[[sweep]]\nkey = "allocation.type"\nvalues = ["oracle"]\n'
    elif message and "gain = -1.0" in message:
        text += '[[sweep]]\nkey = "allocation.gain"\nvalues = [0.1, -1.0]\n'
    elif message and "tilt_error_deg" in message:  # in the schema's range, but no vehicle: found by building it
        text += '[[sweep]]\nkey = "model_error.tilt_error_deg"\nvalues = [0.0, 43.0]\n'
    elif message and "mixes single values" in message:  # the schema takes both, the rows' columns cannot
        text += '[[sweep]]\nkey = "controller.k1"\nvalues = [2.0, [2.0, 2.0, 3.0]]\n'
    elif message and "faults.start" in message:
        text = text.replace("start = [0.2, 0.4]", "start = [0.2, 1.0]")
    elif message and "magic" in message:
        text = text.replace('["nominal", "adaptive"]', '["nominal", "magic"]')
    else:
        return
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as error:
        load_campaign(str(path))
    assert str(error.value).startswith(str(path)) and message.split(": ", 1)[1] in str(error.value)
    assert "\n" not in str(error.value)
    assert main(["campaign", str(path), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_campaign_sweeping_a_vector_key_reports_each_value(tmp_path: Path) -> None:
    text = (CAMPAIGN + '[[sweep]]\nkey = "model_error.center_of_mass_offset"\n'
            "values = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]]\n")
    assert main(["campaign", str(write(tmp_path, text)), "--workers", "1", "--runs", "2",
                 "--out", str(tmp_path / "out")]) == 0
    cells = json.loads((tmp_path / "out" / "statistics.json").read_text())["cells"]
    assert [c["sweep"] for c in cells] == [{"model_error.center_of_mass_offset": [0.0, 0.0, 0.0]},
                                           {"model_error.center_of_mass_offset": [0.0, 0.0, 0.01]}]
    assert "**model_error.center_of_mass_offset = [0.0, 0.0, 0.01]**" in (tmp_path / "out" / "report.md").read_text()


@pytest.mark.slow
def test_statistics_are_strict_json_when_a_sweep_value_is_inf(tmp_path: Path) -> None:
    base = BASE + '[disturbance]\ntype = "wind"\nvelocity = [1.0, 0.0, 0.0]\ngust_velocity = [0.0, 1.0, 0.0]\n'
    text = CAMPAIGN + '[[sweep]]\nkey = "disturbance.gust_start"\nvalues = [0.5, inf]\n'
    assert main(["campaign", str(write(tmp_path, text, base)), "--workers", "1", "--runs", "2",
                 "--out", str(tmp_path / "out")]) == 0

    def refuse(constant: str) -> None:
        raise AssertionError(f"{constant} is not JSON")

    statistics = json.loads((tmp_path / "out" / "statistics.json").read_text(), parse_constant=refuse)
    assert [c["sweep"] for c in statistics["cells"]] == [{"disturbance.gust_start": 0.5},
                                                        {"disturbance.gust_start": None}]


def test_a_campaign_of_unlimited_rotors_flies_without_error_rows(tmp_path: Path) -> None:
    text = CAMPAIGN + '[[sweep]]\nkey = "vehicle.thrust_limits"\nvalues = [true, false]\n'
    assert main(["campaign", str(write(tmp_path, text)), "--workers", "1", "--runs", "2",
                 "--out", str(tmp_path / "out")]) == 0
    rows = rows_of(tmp_path / "out")
    assert rows["error"] == [""] * 8 and "error" not in rows["status"]  # the feasibility LP took the infinite bounds
    unlimited = [i for i, cell in enumerate(rows["cell"]) if cell == 1]
    lost = [rows["weakest_effectiveness"][i] == 0.0 for i in unlimited]
    assert [rows["hover_margin_n"][i] < 0.0 if gone else rows["hover_margin_n"][i] == math.inf
            for i, gone in zip(unlimited, lost, strict=True)] == [True] * len(unlimited)


def test_an_existing_folder_is_never_overwritten(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = write(tmp_path)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "mine.txt").write_text("keep me")
    assert main(["campaign", str(path), "--out", str(tmp_path / "taken")]) == 2
    assert "nothing is overwritten" in capsys.readouterr().err
    assert (tmp_path / "taken" / "mine.txt").read_text() == "keep me"
    assert main(["campaign", str(path), "--out", str(tmp_path / "taken" / "mine.txt")]) == 2
    assert "mine.txt: is a file; give a new folder" in capsys.readouterr().err
    assert (tmp_path / "taken" / "mine.txt").read_text() == "keep me"


def test_the_shipped_campaigns_load() -> None:
    for name in ("single_rotor_hover", "single_rotor_circle", "all_rotors", "adaptive_gain_motor_lag"):
        campaign = load_campaign(name)
        assert campaign.total_runs >= 100 and run(campaign, campaign.total_runs - 1).fault is not None
    assert len(load_campaign("adaptive_gain_motor_lag").cells) == 16


def test_airframe_mistakes_read_alike_in_a_scenario_a_sweep_and_vehicle(tmp_path: Path,
                                                                       capsys: pytest.CaptureFixture) -> None:
    """Issue 31, item 9: `airframe = 5` said one thing in a scenario and another in a sweep; a bad --vehicle table
    was reported as the base scenario's, after the campaign file's own checks."""
    bad = BASE.replace("[initial]", "[vehicle]\nairframe = 5\n[initial]")
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(ScenarioError) as in_scenario:
        parse_scenario_text(bad)
    path = write(tmp_path, CAMPAIGN + '[[sweep]]\nkey = "vehicle.airframe"\nvalues = ["thesis_hexarotor", 5]\n')
    with pytest.raises(ScenarioError) as in_sweep:
        load_campaign(str(path))
    said = str(in_scenario.value).split("vehicle.airframe: ", 1)[1]
    assert said == "must be a string, got 5"
    assert str(in_sweep.value) == f"{path}: sweep[1].values[1]: {said}"
    frame = airframe_file(tmp_path, mass="-1.0")
    for text in (CAMPAIGN, CAMPAIGN + "colour = 1\n"):  # named at once: before the campaign file's own mistakes
        path = write(tmp_path, text)
        capsys.readouterr()
        assert main(["campaign", str(path), "--workers", "1", "--vehicle", str(frame)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"hexarotor: {frame}: body.mass: -1.0 is out of range") and err.count("\n") == 1, err


def parse_scenario_text(text: str):
    from hexarotor.scenario.parse import parse_scenario

    return parse_scenario(text, "bad.toml")


def test_a_sweep_that_no_flown_plugin_reads_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Issue 31, item 9: allocation.leakage (robust's) swept for nominal and adaptive flew cells of identical
    flights and reported them as a sweep."""
    sweep = '[[sweep]]\nkey = "allocation.leakage"\nvalues = [0.0, 0.5]\n'
    path = write(tmp_path, CAMPAIGN + sweep)
    assert main(["campaign", str(path), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err == (f"hexarotor: {path}: sweep[1].key: 'allocation.leakage' is read by none of the allocations the "
                   "campaign flies (nominal, adaptive), so every cell would fly the same flights; robust reads it\n")
    assert len(load_campaign(str(write(tmp_path, CAMPAIGN.replace('"adaptive"]', '"robust"]') + sweep))).cells) == 2
    path = write(tmp_path, CAMPAIGN + '[[sweep]]\nkey = "controller.kx"\nvalues = [1.0, 2.0]\n')
    with pytest.raises(ScenarioError, match=r"sweep\[1\]\.key: 'controller\.kx' is read by none of the controllers "
                                            r"the campaign flies \(backstepping\), so .*; geometric_cascade reads it$"):
        load_campaign(str(path))


def airframe_file(folder: Path, mass: str | None = None, comment: str = "") -> Path:
    """A copy of the shipped thesis airframe as frame.toml in `folder`, its body mass replaced by `mass` (as
    written) and `comment` after it."""
    import re

    from hexarotor.vehicle.airframe import AIRFRAMES_DIR

    text = (AIRFRAMES_DIR / "thesis_hexarotor.toml").read_text()
    assert len(re.findall(r"(?m)^mass = \S+", text)) == 1
    if mass is not None or comment:
        text = re.sub(r"(?m)^mass = (\S+).*$", lambda m: f"mass = {mass or m.group(1)}{comment}", text)
    path = folder / "frame.toml"
    path.write_text(text)
    return path


#: Three ways a campaign names an airframe file: its base scenario, a sweep of vehicle.airframe, --vehicle.
NAMED_BY = {
    "base": (BASE.replace("[initial]", '[vehicle]\nairframe = "frame.toml"\n[initial]'), "", [],
             "the base scenario's vehicle.airframe"),
    "sweep": (BASE, '[[sweep]]\nkey = "vehicle.airframe"\nvalues = ["thesis_hexarotor", "frame.toml"]\n', [],
              "sweep[1].values[1]"),
    "vehicle": (BASE, "", ["--vehicle", "frame.toml"], "--vehicle"),
}


@pytest.mark.parametrize("named_by", list(NAMED_BY))
def test_a_resume_refuses_an_airframe_that_changed_and_names_what_differs(
        tmp_path: Path, named_by: str, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 31, item 5: an airframe edited between an interrupt and --resume once gave a campaign of two vehicles
    (exit 0). The manifest pins every file a flight reads by content: a resume refuses, naming the file and what
    differs; a comment (or 2 for 2.0) changes nothing a flight reads and does not block it."""
    base, sweep, vehicle, role = NAMED_BY[named_by]
    monkeypatch.chdir(tmp_path)  # --vehicle names a file relative to the working folder
    airframe_file(tmp_path)
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 2" if sweep else "runs = 4") + sweep, base)
    out = tmp_path / "out"
    command = ["campaign", str(path), "--workers", "1", *vehicle]
    assert main([*command, "--out", str(tmp_path / "whole")]) == 0
    whole = rows_of(tmp_path / "whole")
    campaign = load_campaign(str(path), vehicle=vehicle[1] if vehicle else None)
    folder, manifest = prepare_folder(campaign, out, None)
    with pytest.raises(KeyboardInterrupt):
        fly_campaign(campaign, folder, manifest, StopsAfter(1))
    pins = {pin["role"]: pin for pin in read_manifest(out)["inputs"]}
    assert pins[role]["path"] == str((tmp_path / "frame.toml").resolve())
    assert pins[role]["content"]["body.mass"] == "2.0" and pins[role]["content"]["rotor[6].spin"] == '"cw"'
    capsys.readouterr()
    airframe_file(tmp_path, mass="3.2")
    for resume in ([*command, "--resume", str(out)], ["campaign", "--resume", str(out)]):
        assert main(resume) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert (f"the airframe {(tmp_path / 'frame.toml').resolve()} ({role}) has changed since the campaign "
                "started: body.mass 2.0 → 3.2; put it back as it was" in err), err
    assert read_manifest(out)["done"] == [0]  # nothing flown, nothing written
    # a --vehicle given to the resume must be the one the campaign started with, even one of the same contents
    assert main(["campaign", "--resume", str(out), "--vehicle", "thesis_hexarotor"]) == 2
    err = capsys.readouterr().err
    expected = ("sweeps vehicle.airframe" if sweep else "not --vehicle thesis_hexarotor: give the same --vehicle"
                if vehicle else "its campaign was started without --vehicle: leave --vehicle out")
    assert err.count("\n") == 1 and expected in err and (
        not vehicle or "its campaign was started with --vehicle " in err), err
    airframe_file(tmp_path, mass="2", comment="  # the same vehicle, written otherwise")
    assert main([*command, "--resume", str(out)]) == 0
    assert rows_of(out) == whole


def test_the_flights_fly_the_airframe_the_campaign_pinned(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """An airframe read once when the campaign is loaded: a file edited while it flies changes no flight of it, and
    a shipped airframe (read from the package, which a new release may change) is pinned as well."""
    from hexarotor.campaign.runs import scenario

    airframe_file(tmp_path)
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 2"),
                 BASE.replace("[initial]", '[vehicle]\nairframe = "frame.toml"\n[initial]'))
    campaign = load_campaign(str(path))
    airframe_file(tmp_path, mass="3.2")
    assert scenario(campaign, run(campaign, 1), "nominal").airframe.mass == 2.0
    assert load_campaign(str(path)).airframe(str((tmp_path / "frame.toml").resolve())).mass == 3.2
    # The default airframe of a base that names none: pinned from the package, shipped.
    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 2"))
    assert main(["campaign", str(path), "--workers", "1", "--out", str(tmp_path / "out"), "--runs", "1"]) == 0
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    (shipped,) = [pin for pin in manifest["inputs"] if pin["role"] == "the base scenario's vehicle.airframe"]
    assert shipped["shipped"] and shipped["path"].endswith("thesis_hexarotor.toml") and shipped["content"]
    # Another release, whose thesis_hexarotor is heavier: a resume of the unfinished campaign is refused.
    import hexarotor.vehicle.airframe as airframes

    release = tmp_path / "release"
    release.mkdir()
    for name, shipped_path in airframes.shipped_airframes().items():
        (release / f"{name}.toml").write_text(shipped_path.read_text())
    airframe_file(release, mass="2.5").rename(release / "thesis_hexarotor.toml")
    monkeypatch.setattr(airframes, "AIRFRAMES_DIR", release)
    manifest["done"], manifest["complete"] = [], False
    (tmp_path / "out" / "manifest.json").write_text(json.dumps(manifest))
    capsys.readouterr()
    assert main(["campaign", "--resume", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert ("the shipped airframe thesis_hexarotor (the base scenario's vehicle.airframe; another hexarotor "
            "version?) has changed since the campaign started: body.mass 2.0 → 2.5" in err), err
    assert err.count("\n") == 1, err


def test_a_resume_says_what_else_differs_and_reads_an_older_manifest(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture) -> None:
    from hexarotor.campaign.shards import legacy_digest

    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 4"))
    campaign = load_campaign(str(path))
    folder, manifest = prepare_folder(campaign, tmp_path / "out", None)
    with pytest.raises(KeyboardInterrupt):
        fly_campaign(campaign, folder, manifest, StopsAfter(1))
    capsys.readouterr()
    cases = (
        (["--runs", "5"], "its campaign has 4 runs, not 5: give --runs 4, or leave FILE and --runs out"),
        (["--vehicle", "tilted_octorotor"], "its campaign was started without --vehicle: leave --vehicle out"),
    )
    for options, expected in cases:
        assert main(["campaign", str(path), "--workers", "1", "--resume", str(folder), *options]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
    path.write_text(CAMPAIGN.replace("runs = 6", "runs = 4").replace("seed = 11", "seed = 12"))
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(folder)]) == 2
    assert f"the campaign file {path} has changed since the campaign started: seed 11 → 12;" in capsys.readouterr().err
    path.write_text("# a comment, and the keys in another order\n" + CAMPAIGN.replace("runs = 6", "runs = 4").replace(
        'name = "small"\n', "").replace("seed = 11\n", 'seed = 11\nname  =  "small"  # the same\n'))
    assert load_campaign(str(path)).inputs[0].content == campaign.inputs[0].content
    # A manifest of an earlier version (no pins, the digest of the raw texts): a resume that would fly is refused,
    # the rows it holds stay readable, and the resume of a finished one still writes its results.
    from hexarotor.campaign.shards import SHARD_IDENTITY, write_shard

    def as_earlier_version(done: list[int]) -> None:
        """The folder as the version before pins wrote it: no inputs, the digest of the raw texts, in its shards
        too."""
        old = read_manifest(folder)
        old.pop("inputs", None)
        old["digest"], old["done"] = legacy_digest(campaign), done
        for index in done:
            shard = folder / "shards" / f"shard-{index:06d}.parquet"
            identity = json.loads(pq.read_schema(shard).metadata[SHARD_IDENTITY])
            write_shard(folder, index, pq.read_table(shard).to_pylist(), {**identity, "digest": old["digest"]})
        (folder / "manifest.json").write_text(json.dumps(old))

    path.write_text(CAMPAIGN.replace("runs = 6", "runs = 4"))
    as_earlier_version([0])
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "its manifest is from an earlier hexarotor" in err and err.count("\n") == 1, err
    assert len(read_rows(folder)) == 4
    fly_campaign(campaign, *prepare_folder(campaign, tmp_path / "ref", None), InProcess())  # its other shard
    shard = Path("shards") / "shard-000001.parquet"
    (folder / shard).write_bytes((tmp_path / "ref" / shard).read_bytes())
    as_earlier_version([0, 1])
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(folder)]) == 0
    assert "flown again" not in capsys.readouterr().err and (folder / "report.md").exists()


if os.environ.get("HEXAROTOR_SKIP_SLOW"):  # pragma: no cover
    pytest.skip("slow", allow_module_level=True)


def test_every_fault_key_has_a_working_default(tmp_path: Path) -> None:  # the default start (5 s) needs 6 s flights
    campaign = load_campaign(str(write(tmp_path, CAMPAIGN.split("[faults]")[0], BASE.replace("1.0\n", "6.0\n", 1))))
    fault = run(campaign, 0).fault
    assert len(fault.rotors) == 1 and 0.0 <= fault.effectiveness[0] <= 1.0 and fault.start == 5.0


def test_record_worst_writes_the_worst_flights_with_their_scenarios(tmp_path: Path) -> None:
    import rerun as rr

    from hexarotor.cli.campaign import record_worst_flights

    path = write(tmp_path)
    rows = fly(path, tmp_path / "out")
    campaign = load_campaign(str(path))
    recording = record_worst_flights(campaign, rows, 2, tmp_path / "worst.rrd")
    entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(str(recording)).stream().to_chunks()}
    for allocation in ("nominal", "adaptive"):
        mine = [i for i, a in enumerate(rows["allocation"]) if a == allocation]
        worst = max(mine, key=lambda i: (rows["status"][i] == "diverged", rows["post_fault_position_rms_m"][i] or 0))
        root = f"/runs/{allocation}-run{rows['run'][worst]:06d}"
        assert f"{root}/scenario" in entities and f"{root}/plots/position" in entities
        assert sum(e.startswith(f"/runs/{allocation}-run") and e.endswith("/scenario") for e in entities) == 2


def test_a_run_that_raises_is_an_error_row_and_the_campaign_goes_on(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import hexarotor.campaign.shards as campaign_module

    path = write(tmp_path)
    real = campaign_module._flight_rows

    def failing(campaign, specs, *arguments):
        if any(spec.index == 3 for spec in specs):
            raise RuntimeError("a broken plug-in")
        return real(campaign, specs, *arguments)

    monkeypatch.setattr(campaign_module, "_flight_rows", failing)
    for out, executor in (("out", InProcess()), ("batched", InProcess(2, 256))):  # a shard, or all in one batch
        rows = fly(path, tmp_path / out, executor)
        bad = [i for i, r in enumerate(rows["run"]) if r == 3]
        assert [rows["status"][i] for i in bad] == ["error", "error"]
        assert all(rows["error"][i] == "run 3: RuntimeError: a broken plug-in" for i in bad)
        assert sum(s == "error" for s in rows["status"]) == 2 and len(rows["run"]) == 12  # run 2, its shard-mate, flew


def test_statistics_on_rows_with_a_known_answer() -> None:
    # Runs 0-3 flown by a and b: a wins run 0 (1 < 2 mm), ties run 1 (both diverged), wins run 2 (b diverged), loses
    # run 3 (a diverged): a beats b in 2.5 of 4; the only run both completed has RMS ratio 0.5.
    statuses = {"a": ["completed", "diverged", "completed", "diverged"],
                "b": ["completed", "diverged", "diverged", "completed"]}
    rms = {"a": [1e-3, 9.0, 3e-3, 9.0], "b": [2e-3, 9.0, 9.0, 4e-3]}
    recovery = {"a": [0.5, None, None, None], "b": [1.5, None, None, 2.5]}
    columns: dict[str, list] = {k: [] for k in ("run", "cell", "allocation", "status", "hover_feasible",
                                                "peak_feasible", "recovery_time_s", "saturated_fraction",
                                                "post_fault_position_rms_m", "post_fault_position_max_m")}
    for allocation in ("a", "b"):
        for run_index in range(4):
            for key, value in (("run", run_index), ("cell", 0), ("allocation", allocation),
                               ("status", statuses[allocation][run_index]), ("hover_feasible", run_index < 2),
                               ("peak_feasible", True), ("recovery_time_s", recovery[allocation][run_index]),
                               ("saturated_fraction", 0.25 * run_index),
                               ("post_fault_position_rms_m", rms[allocation][run_index]),
                               ("post_fault_position_max_m", 2 * rms[allocation][run_index])):
                columns[key].append(value)
    stats = statistics(columns, ["a", "b"])["cells"][0]
    a = stats["allocations"]["a"]
    assert a["all"]["diverged"]["value"] == 0.5 and a["all"]["recovered"]["value"] == 0.25
    low, high = wilson_by_hand(2, 4)
    assert (a["all"]["diverged"]["low"], a["all"]["diverged"]["high"]) == pytest.approx((low, high), abs=1e-12)
    assert a["all"]["post_fault_rms_m"]["p50"]["value"] == pytest.approx(2e-3)  # completed flights only
    assert a["all"]["recovery_time_s"]["p50"]["value"] == 0.5
    assert a["feasible"]["flights"] == 2 and a["infeasible"]["flights"] == 2
    assert a["all"]["saturated_fraction_mean"] == pytest.approx((0.0 + 0.5) / 2)
    pair = stats["paired"]["a vs b"]
    assert pair["a_beats_b"]["value"] == 2.5 / 4
    assert pair["median_rms_ratio"]["value"] == 0.5
    assert pair["a_diverged_b_completed"] == [3] and pair["b_diverged_a_completed"] == [2]
    table = report_table({"cells": [stats]})
    assert "| a vs b | 62.5 % [" in table and "| 1 (runs 3) | 1 (runs 2) |" in table


def test_hostile_cases_found_by_a_second_reading(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # No run has a fault (a fault-free baseline): the report is still written (no log axis over nothing). A fault
    # that would start after the flight is refused instead (test_bad_campaign_files_are_one_line_errors).
    path = write(tmp_path, CAMPAIGN.replace("count = [1, 2]", "count = [0]").replace("runs = 6", "runs = 2"))
    assert main(["campaign", str(path), "--workers", "1", "--out", str(tmp_path / "late")]) == 0
    assert (tmp_path / "late" / "report.md").exists()
    # A resume of a finished campaign keeps the user's files; a second --record-worst gets a new name.
    (tmp_path / "late" / "report.md").write_text("my notes")
    for _ in range(2):
        assert main(["campaign", str(path), "--workers", "1", "--resume", str(tmp_path / "late"),
                     "--record-worst", "1"]) == 0
    assert (tmp_path / "late" / "report.md").read_text() == "my notes"
    assert (tmp_path / "late" / "worst.rrd").exists() and (tmp_path / "late" / "worst-2.rrd").exists()
    # A damaged shard is flown again on resume; the rows are those of the intact campaign.
    rows = rows_of(tmp_path / "late")
    (tmp_path / "late" / "shards" / "shard-000000.parquet").write_bytes(b"x" * 100)
    assert main(["campaign", str(path), "--workers", "1", "--resume", str(tmp_path / "late")]) == 0
    assert rows_of(tmp_path / "late") == rows
    capsys.readouterr()
    # Values a scenario cannot hold, a base that is not TOML, a manifest that is not one: one line, exit 2.
    for text, expected in (
        (CAMPAIGN + '[[sweep]]\nkey = "allocation.gain"\nvalues = [0.1, nan]\n', "sweep[1].values[1]: must be"),
        (CAMPAIGN.replace('base = "base.toml"', 'base = "notes.txt"'), "base: "),
    ):
        (tmp_path / "notes.txt").write_text("not toml at all")
        bad = write(tmp_path / "bad" if (tmp_path / "bad").mkdir(exist_ok=True) is None else tmp_path, text)
        (bad.parent / "notes.txt").write_text("not toml at all")
        assert main(["campaign", str(bad), "--workers", "1"]) == 2
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1, err
    # A file name holding ": " is named whole, and the run's own name does not leak into the message.
    colon = tmp_path / "x: y.toml"
    colon.write_text(CAMPAIGN + '[[sweep]]\nkey = "model_error.tilt_error_deg"\nvalues = [43.0]\n')
    assert main(["campaign", str(colon), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{colon}: run 0 (model_error.tilt_error_deg = 43.0, nominal): model_error.tilt_error_deg: " in err
    assert "y-000000" not in err, err
    (tmp_path / "late" / "manifest.json").write_text("[]")
    assert main(["campaign", str(path), "--resume", str(tmp_path / "late")]) == 2
    assert "not a campaign manifest" in capsys.readouterr().err
    # Seeds beyond 2⁵³ stay exact.
    big = parse_campaign(CAMPAIGN.replace("seed = 11", "seed = 9007199254740993"), "x", folder=tmp_path)
    assert big.seed == 9007199254740993 and run(big, 0) != run(
        parse_campaign(CAMPAIGN.replace("seed = 11", "seed = 9007199254740992"), "x", folder=tmp_path), 0)


def test_plots_of_a_campaign_whose_flights_all_diverged_warn_of_nothing(tmp_path: Path) -> None:
    import warnings

    from hexarotor.campaign.report import plots

    rows = {"status": ["diverged"] * 4, "allocation": ["nominal", "adaptive"] * 2,
            "weakest_effectiveness": [0.0, 0.0, 0.2, 0.2], "post_fault_position_rms_m": [None] * 4,
            "hover_feasible": [False, False, True, True], "peak_feasible": [False, False, True, True], "cell": [0] * 4}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "All-NaN slice encountered" was printed to the user
        figures = plots(rows, ["nominal", "adaptive"], tmp_path / "figures")
    assert len(figures) == 3 and all(f.stat().st_size > 0 for f in figures)


def test_a_shard_types_a_column_that_is_null_in_all_its_rows(tmp_path: Path) -> None:
    """A shard without a crash has crash_time_s null in every row, another one a float: both are float64, so the
    shards read as one table (pyarrow refused to merge null with double)."""
    import pyarrow.parquet as pq

    (tmp_path / "shards").mkdir()
    write_shard(tmp_path, 0, [{"run": 0, "crash_time_s": None, "crash_reason": ""}])
    write_shard(tmp_path, 1, [{"run": 1, "crash_time_s": 1.25, "crash_reason": "impact_speed"}])
    table = pq.read_table(tmp_path / "shards")
    assert str(table.schema.field("crash_time_s").type) == "double"
    assert sorted(table.column("crash_time_s").to_pylist(), key=str) == [1.25, None]
