"""Rerun recordings read back with rerun.chunk.RrdReader (no viewer): layout, row counts, values, events,
blueprint, compare subtrees, and a valid closed file after divergence or an exception (signals: test_signals.py)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import KeepLog

from hexarotor.cli import main as cli
from hexarotor.io.recording import PLOTS, POSE_RATE, Recording
from hexarotor.io.recording_reader import RecordingReader
from hexarotor.io.summary import run_summary
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario

RERUN = Path(sys.executable).with_name("rerun")


class Recorded(RecordingReader):
    """A recording's chunks by entity path (hexarotor.io.recording_reader), with a run's events as plain lines."""

    def events(self, root: str) -> list[str]:
        return self.texts(f"{root}/events")[1]


def assert_closed(path: Path) -> None:
    assert path.read_bytes()[-16:].find(b"RRF2FOOT") >= 0, "the recording has no footer: it was not closed"
    done = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def single(tmp_path_factory) -> tuple[Recorded, KeepLog, dict]:
    """circle_fault for 13 s (the fault at 12 s), recorded, with the in-memory log kept alongside."""
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    scenario = load_scenario("circle_fault").with_duration(13.0)
    keep = KeepLog()
    with Recording(scenario, ["adaptive"], path=path) as recording:
        simulation = build_simulation(scenario)
        recorder = recording.run("adaptive", simulation.model, scenario.control_rate)
        result = simulation.run([recorder, keep])
        summary = run_summary(scenario, result)
        recorder.finish(summary)
    assert_closed(path)
    return Recorded(path), keep, summary


def test_documented_entities_exist(single) -> None:
    recorded, _, _ = single
    root = "/runs/adaptive"
    expected = ["/scenario", "/world/floor", "/world/axes", "/world/reference_path", f"{root}/vehicle",
                f"{root}/vehicle/thrust", f"{root}/vehicle/geometry/hub", f"{root}/vehicle/geometry/propeller_1",
                f"{root}/vehicle/geometry/arm_6", f"{root}/events", f"{root}/summary", f"{root}/flown_path/000000"]
    expected += [f"{root}/plots/{plot.name}" for plot in PLOTS]
    missing = [e for e in expected if e not in recorded.chunks]
    assert not missing


def test_time_series_have_one_row_per_control_step(single) -> None:
    recorded, _keep, summary = single
    for plot in PLOTS:
        assert recorded.rows(f"/runs/adaptive/plots/{plot.name}") == summary["steps"] == 13000, plot.name
    stride = round(1000 / POSE_RATE)
    assert recorded.rows("/runs/adaptive/vehicle") == math.ceil(13000 / stride)
    assert recorded.rows("/runs/adaptive/vehicle/thrust") == math.ceil(13000 / stride)


def test_values_read_back_equal_the_log(single) -> None:
    recorded, keep, _ = single
    log = keep.log
    times, values = recorded.column("/runs/adaptive/plots/position", "Scalars:scalars")
    np.testing.assert_array_equal(times, np.round(log.time * 1e9).astype(np.int64))
    for row in (0, 6543, 12999):
        np.testing.assert_array_equal(values[row][:3], log.position[row])
        np.testing.assert_array_equal(values[row][3:], log.reference_position[row])
    _pose_times, translations = recorded.column("/runs/adaptive/vehicle", "Transform3D:translation")
    np.testing.assert_allclose(translations[10][0], log.position[10 * round(1000 / POSE_RATE)], rtol=1e-6)
    _, thrust = recorded.column("/runs/adaptive/plots/thrust", "Scalars:scalars")
    np.testing.assert_array_equal(thrust[12500][6:], log.thrust_delivered[12500])


def test_fault_event_time_and_text(single) -> None:
    recorded, _, _ = single
    times, texts = recorded.texts("/runs/adaptive/events")
    faults = [(int(t), text) for t, text in zip(times, texts, strict=True) if text.startswith("fault_start")]
    assert faults == [(12_000_000_000, "fault_start: rotors 1, 2, 3, 4, 5, 6: effectiveness drops to "
                                       "0.7, 0.8, 0.65, 0.75, 0.85, 0.7")]
    assert texts[0].startswith("run_start: circle_fault with adaptive allocation: 13000 control steps")
    assert texts[-1].startswith("run_end: completed after 13.000 s: position RMS")
    assert "post-fault RMS" in texts[-1] and "last 5 s RMS" in texts[-1]


def test_recording_explains_itself(single) -> None:
    recorded, _, summary = single
    assert recorded.static_text("/scenario") == load_scenario("circle_fault").text
    assert json.loads(recorded.static_text("/runs/adaptive/summary"))["metrics"] == summary["metrics"]
    assert len(recorded.reader.blueprints()) == 1


def test_compare_recording_holds_one_subtree_per_allocation(tmp_path: Path) -> None:
    path = tmp_path / "compare.rrd"
    code = cli.main(["compare", "circle_fault", "--duration", "2", "--rrd", str(path),
                     "--summary", str(tmp_path / "c.json")])
    assert code == 0
    assert_closed(path)
    recorded = Recorded(path)
    for allocation in ("nominal", "adaptive", "oracle"):
        assert recorded.rows(f"/runs/{allocation}/plots/position_error") == 200  # the CLI's 100 Hz by default
        assert f"/runs/{allocation}/vehicle/geometry/hub" in recorded.chunks
    assert len(recorded.reader.blueprints()) == 1
    # --full-rate: every control step; the default keeps every tenth of them (1 kHz → 100 Hz), exactly
    full = tmp_path / "full.rrd"
    assert cli.main(["compare", "circle_fault", "--duration", "2", "--rrd", str(full), "--full-rate",
                     "--summary", str(tmp_path / "f.json")]) == 0
    dense = Recorded(full)
    assert dense.rows("/runs/adaptive/plots/position_error") == 2000
    times, values = recorded.column("/runs/adaptive/plots/thrust", "Scalars:scalars")
    all_times, all_values = dense.column("/runs/adaptive/plots/thrust", "Scalars:scalars")
    np.testing.assert_array_equal(times, all_times[::10])
    np.testing.assert_array_equal(np.array(values), np.array(all_values)[::10])
    assert full.stat().st_size > 3 * path.stat().st_size  # (2 s: the static geometry is a large share)


def test_divergence_leaves_a_closed_recording(tmp_path: Path) -> None:
    scenario = tmp_path / "lose_two.toml"
    scenario.write_text('duration = 5\n[simulation]\ndivergence_limit = 0.5\n[initial]\nposition = [0, 0, 1]\n'
                        '[reference]\ntype = "hover"\nposition = [0, 0, 1]\n[allocation]\ntype = "nominal"\n'
                        '[[faults]]\nrotors = [1, 2]\neffectiveness = 0.0\nstart = 1.0\n')
    rrd = tmp_path / "d.rrd"
    assert cli.main(["run", str(scenario), "--rrd", str(rrd), "--full-rate", "--summary",
                     str(tmp_path / "d.json")]) == 3
    assert_closed(rrd)
    summary = json.loads((tmp_path / "d.json").read_text())
    recorded = Recorded(rrd)
    assert recorded.rows("/runs/nominal/plots/position") == summary["steps"]
    events = recorded.events("/runs/nominal")
    assert events[-2].startswith("diverged: position error") and events[-1].startswith("run_end: diverged")


def test_an_exception_leaves_a_closed_recording(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    class BrokenSink:
        """A log sink that fails on the second chunk (after 10 000 rows)."""

        def __init__(self) -> None:
            self.chunks = 0

        def add(self, chunk) -> None:
            self.chunks += 1
            if self.chunks == 2:
                raise RuntimeError("sink broke")

        def event(self, event) -> None:
            pass

    def fly_with_a_broken_sink(scenarios, recording, log=None):
        (scenario,) = scenarios
        simulation = build_simulation(scenario)
        recorder = recording.run(scenario.allocation, simulation.model, scenario.control_rate)
        try:
            simulation.run([recorder, BrokenSink()])
        except BaseException as error:
            recorder.fail(error)
            raise
        raise AssertionError("the sink should have raised")

    monkeypatch.setattr(cli, "_fly", fly_with_a_broken_sink)
    rrd = tmp_path / "e.rrd"
    with pytest.raises(RuntimeError, match="sink broke"):
        cli.main(["run", "hover", "--rrd", str(rrd), "--full-rate", "--summary", str(tmp_path / "e.json")])
    assert_closed(rrd)
    recorded = Recorded(rrd)
    assert recorded.rows("/runs/nominal/plots/position") == 10000  # the recorder had the chunk the sink broke on
    assert recorded.events("/runs/nominal")[-1] == "error: RuntimeError: sink broke"


def test_no_record_writes_no_recording(tmp_path: Path) -> None:
    assert cli.main(["run", "hover", "--duration", "0.5", "--no-record", "--summary", str(tmp_path / "s.json")]) == 0
    assert not list(tmp_path.glob("*.rrd"))
    assert cli.main(["run", "hover", "--no-record", "--spawn"]) == 2


def test_an_existing_recording_is_not_overwritten(tmp_path: Path) -> None:
    rrd = tmp_path / "mine.rrd"
    rrd.write_bytes(b"precious")
    assert cli.main(["run", "hover", "--duration", "0.5", "--rrd", str(rrd), "--summary",
                     str(tmp_path / "s.json")]) == 2
    assert rrd.read_bytes() == b"precious"


def test_an_unreachable_viewer_is_one_line_before_the_flight(tmp_path: Path) -> None:
    summary = tmp_path / "s.json"
    done = subprocess.run([sys.executable, "-m", "hexarotor", "run", "hover", "--duration", "0.5", "--connect",
                           "rerun+http://127.0.0.1:9/proxy", "--summary", str(summary)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "hexarotor: --connect: no Rerun viewer answers at rerun+http://127.0.0.1:9/proxy (Connection refused); "
        "start one with `rerun --bind 127.0.0.1` or write a file with --rrd"]
    assert done.stdout == "" and not summary.exists()
    assert cli.main(["run", "hover", "--connect", "not an address"]) == 2


def test_a_viewer_lost_during_the_flight_costs_nothing_but_the_stream(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    from hexarotor.errors import RecordingError
    from hexarotor.io import outputs, recording

    def lost(self) -> None:
        self.stream.disconnect()
        raise RecordingError(f"the recording could not be delivered to {self.destination}: connection reset")

    monkeypatch.setattr(outputs, "check_viewer_address", lambda address: None)
    monkeypatch.setattr(recording.Recording, "close", lost)
    monkeypatch.setattr(recording.rr.RecordingStream, "connect_grpc", lambda self, *a, **k: None)
    summary = tmp_path / "s.json"
    code = cli.main(["run", "hover", "--duration", "0.5", "--connect", "rerun+http://127.0.0.1:9876/proxy",
                     "--summary", str(summary)])
    assert code == 2
    assert json.loads(summary.read_text())["status"] == "completed"  # written before the stream was closed


def test_rotor_speed_plot_for_rotor_speed_motors(tmp_path: Path, single) -> None:
    """A vehicle with rotor-speed motors gets …/plots/rotor_speed, one row per control step, equal to the log's
    speeds; a thrust-lag vehicle has no such entity."""
    path = tmp_path / "x500.rrd"
    scenario = load_scenario("x500_motor_steps").with_duration(0.3)
    keep = KeepLog()
    with Recording(scenario, ["open_loop"], path=path) as recording:
        simulation = build_simulation(scenario)
        recorder = recording.run("open_loop", simulation.model, scenario.control_rate)
        result = simulation.run([recorder, keep])
        recorder.finish(run_summary(scenario, result))
    recorded = Recorded(path)
    assert recorded.rows("/runs/open_loop/plots/rotor_speed") == 300
    _, values = recorded.column("/runs/open_loop/plots/rotor_speed", "Scalars:scalars")
    np.testing.assert_array_equal(np.array(values), keep.log.rotor_speed)
    assert "/runs/adaptive/plots/rotor_speed" not in single[0].chunks  # the thesis vehicle's motors have no speed


def test_decimated_plots_keep_every_kth_step_across_chunks(tmp_path: Path) -> None:
    """plot_rate 300 Hz at 1 kHz: every third control step of the run, also where a chunk of 128 rows (not a
    multiple of 3) ends, equal to the in-memory log's rows."""
    from dataclasses import replace

    scenario = load_scenario("circle_fault").with_duration(1.0)
    path = tmp_path / "k.rrd"
    keep = KeepLog()
    with Recording(scenario, ["adaptive"], path=path, plot_rate=1000.0 / 3) as recording:
        simulation = build_simulation(scenario)
        simulation = replace(simulation, settings=replace(simulation.settings, chunk_rows=128))
        recorder = recording.run("adaptive", simulation.model, scenario.control_rate)
        simulation.run([recorder, keep])
    recorded = Recorded(path)
    times, values = recorded.column("/runs/adaptive/plots/position", "Scalars:scalars")
    np.testing.assert_array_equal(times, np.round(keep.log.time[::3] * 1e9).astype(np.int64))
    np.testing.assert_array_equal(np.array(values)[:, :3], keep.log.position[::3])
    with pytest.raises(ValueError, match="plot_rate"):
        Recording(scenario, ["adaptive"], path=tmp_path / "z.rrd", plot_rate=0.0)


def test_onboard_readings_and_estimate_are_recorded(tmp_path: Path, single) -> None:
    """An x500 with every onboard sensor and the filter: …/onboard/<sensor> holds each reading at the steps its
    sensor released one (its own rate, not thinned by the plot rate), equal to the log's columns; the estimate
    entities hold the estimate beside the truth and the (wrapped) error beside the filter's 1σ at the plot rate;
    the blueprint gets an `onboard` tab. A vehicle without the suite has no such entity."""
    from dataclasses import replace

    import rerun.blueprint as rrb

    from hexarotor.controllers.kinematics import wrap_angle
    from hexarotor.io.recording import blueprint, onboard_plots
    from hexarotor.scenario.parse import parse_scenario

    text = load_scenario("x500_hover_onboard").text.replace("duration = 10.0", "duration = 0.6") + """
[sensors.gnss]
[sensors.barometer]
[sensors.magnetometer]
[sensors.esc]
update_rate = 300.0
"""
    scenario = parse_scenario(text, "onboard.toml")
    path = tmp_path / "onboard.rrd"
    keep = KeepLog()
    with Recording(scenario, ["prioritized"], path=path, plot_rate=100.0) as recording:
        simulation = build_simulation(scenario)
        simulation = replace(simulation, settings=replace(simulation.settings, chunk_rows=128))
        columns = simulation.layout.sensor_columns
        recorder = recording.run("prioritized", simulation.model, scenario.control_rate, columns)
        simulation.run([recorder, keep])
    assert_closed(path)
    recorded, log = Recorded(path), keep.log
    root = "/runs/prioritized/onboard"
    names = {p.name for p in onboard_plots(columns)}
    assert names == {"imu_gyro", "imu_accel", "gnss_position", "gnss_velocity", "mocap_position",
                     "mocap_attitude_deg", "barometer", "magnetometer", "rotor_speed_measured",
                     "estimate_position", "estimate_position_error", "estimate_velocity", "estimate_velocity_error",
                     "estimate_attitude_deg", "estimate_attitude_error_deg", "estimate_gyroscope_bias",
                     "estimate_accelerometer_bias"}
    nanoseconds = np.round(log.time * 1e9).astype(np.int64)
    for entity, first, width, scale in (("imu_accel", "imu_accel_x", 3, 1.0), ("gnss_velocity", "gnss_vx", 3, 1.0),
                                        ("mocap_attitude_deg", "mocap_roll", 3, 180.0 / math.pi),
                                        ("barometer", "barometer_altitude", 1, 1.0),
                                        ("rotor_speed_measured", "rotor_speed_measured_1", 4, 1.0)):
        start = log.layout.columns[first].start
        expected = log.data[: log.rows, start:start + width]
        released = np.isfinite(expected[:, 0])
        assert 0 < released.sum() < log.rows or entity == "imu_accel", entity
        times, values = recorded.column(f"{root}/{entity}", "Scalars:scalars")
        np.testing.assert_array_equal(times, nanoseconds[released], err_msg=entity)
        np.testing.assert_allclose(np.array(values), expected[released] * scale, rtol=1e-15, err_msg=entity)
    assert recorded.rows(f"{root}/gnss_position") == 5  # 10 Hz, 0.1 s late: released at 0.1, 0.2, …, 0.5 s
    assert recorded.rows(f"{root}/rotor_speed_measured") == 180  # 300 Hz keeps its mean on the 1 kHz grid
    times, values = recorded.column(f"{root}/estimate_attitude_error_deg", "Scalars:scalars")
    np.testing.assert_array_equal(times, nanoseconds[::10])
    estimate = np.column_stack([log.column(f"estimate_{a}")[:, 0] for a in ("roll", "pitch", "yaw")])[::10]
    std = np.column_stack([log.column(f"estimate_std_{a}")[:, 0] for a in ("roll", "pitch", "yaw")])[::10]
    np.testing.assert_allclose(np.array(values), np.degrees(np.hstack([wrap_angle(estimate - log.attitude[::10]),
                                                                       std])), rtol=1e-12, atol=1e-15)
    _, values = recorded.column(f"{root}/estimate_position", "Scalars:scalars")
    estimate = np.column_stack([log.column(f"estimate_{a}")[:, 0] for a in "xyz"])[::10]
    np.testing.assert_array_equal(np.array(values), np.hstack([estimate, log.position[::10]]))
    assert isinstance(blueprint(["prioritized"], columns).root_container, rrb.Tabs)
    assert not isinstance(blueprint(["prioritized"]).root_container, rrb.Tabs)
    assert not [e for e in single[0].chunks if "/onboard/" in e]
