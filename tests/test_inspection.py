"""`hexarotor inspect` and `hexarotor plot`: a recording's runs, steps, events, scenario and summaries read back
without a viewer, and PNG figures of the flights of a recording or a time-series log, without a display."""

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from hexarotor.cli.main import main
from hexarotor.io.flight_figures import FIGURES
from hexarotor.io.recording_reader import RecordingReader, flights_of_recording, flights_of_timeseries
from hexarotor.scenario.parse import load_scenario


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("inspect")
    assert main(["compare", "circle_fault", "--duration", "2", "--full-rate", "--rrd", str(folder / "c.rrd"),
                 "--summary", str(folder / "c.json")]) == 0
    assert main(["run", "circle_fault", "--duration", "2", "--allocation", "adaptive", "--no-record", "--log",
                 str(folder / "a.parquet"), "--summary", str(folder / "a.json")]) == 0
    return folder


def test_inspect_reports_what_the_recording_holds(flown: Path, capsys: pytest.CaptureFixture) -> None:
    capsys.readouterr()
    assert main(["inspect", str(flown / "c.rrd"), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    summaries = {s["allocation"]: s for s in json.loads((flown / "c.json").read_text())["runs"]}
    assert sorted(r["run"] for r in document["runs"]) == ["adaptive", "nominal", "oracle"]
    for run in document["runs"]:
        summary = summaries[run["run"]]
        assert run["status"] == "completed" and run["steps"] == summary["steps"] == 2000
        # the simulated time is the summary's (2 s), not the last plot row's (1.999 s: a row opens its step)
        assert run["plot_rows"] == 2000 and run["duration_s"] == summary["simulated_s"] == pytest.approx(2.0)
        assert run["metrics"] == summary["metrics"]
        assert run["events"][0]["event"].startswith("run_start:")
        assert len(run["events"]) == len(summary["events"])
    assert document["scenario"] == load_scenario("circle_fault").text
    assert "/runs/adaptive/plots/thrust" in document["entities"]
    assert main(["inspect", str(flown / "c.rrd"), "--scenario"]) == 0
    text = capsys.readouterr().out
    assert "3 run(s)" in text and "run adaptive: completed, 2000 control steps" in text and "[reference]" in text


def test_the_figures_data_are_the_flight_s(flown: Path) -> None:
    flights = {f.name: f for f in flights_of_recording(RecordingReader(flown / "c.rrd"))}
    (logged,) = flights_of_timeseries(flown / "a.parquet")
    table = pq.read_table(flown / "a.parquet").to_pydict()
    adaptive = flights["adaptive"]
    assert logged.name == "adaptive" and adaptive.time.size == logged.time.size == 2000
    np.testing.assert_array_equal(adaptive.time, np.round(np.asarray(table["time"]) * 1e9) / 1e9)
    np.testing.assert_array_equal(logged.position[:, 2], table["z"])
    np.testing.assert_allclose(adaptive.position, logged.position, rtol=0, atol=1e-12)  # one flight, two files
    np.testing.assert_allclose(adaptive.thrust_delivered, logged.thrust_delivered, rtol=0, atol=1e-12)
    np.testing.assert_allclose(adaptive.attitude_deg, logged.attitude_deg, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(logged.effectiveness_estimate[:, 0], table["effectiveness_estimate_1"])
    assert np.all(np.isnan(flights["nominal"].effectiveness_estimate))  # no estimate: NaN, not a line at 0


def test_plot_writes_the_figures_and_never_over_existing_ones(flown: Path, capsys: pytest.CaptureFixture) -> None:
    for source in ("c.rrd", "a.parquet"):
        out = flown / f"{source}-figures"
        assert main(["plot", str(flown / source), "--out", str(out)]) == 0
        for name in FIGURES:
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        before = (out / "thrust.png").stat().st_mtime_ns
        capsys.readouterr()
        assert main(["plot", str(flown / source), "--out", str(out)]) == 2
        assert "exists" in capsys.readouterr().err and (out / "thrust.png").stat().st_mtime_ns == before
        assert main(["plot", str(flown / source), "--out", str(out), "--force"]) == 0


def test_bad_files_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "junk.rrd").write_bytes(b"not a recording")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet")
    (tmp_path / "notes.txt").write_text("x")
    for args, expected in ((["inspect", str(tmp_path / "junk.rrd")], "not a readable Rerun recording"),
                           (["inspect", str(tmp_path / "none.rrd")], "no such file"),
                           (["inspect", str(tmp_path / "notes.txt")], "ends in .rrd"),
                           (["plot", str(tmp_path / "junk.parquet")], "not a readable Parquet"),
                           (["plot", str(tmp_path / "notes.txt")], "give a recording (.rrd) or")):
        capsys.readouterr()
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, err


def test_inspect_and_plot_list_the_runs_in_the_order_flown(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["compare", "hover", "--duration", "0.3", "--allocations", "oracle,nominal,adaptive", "--rrd",
                 str(tmp_path / "o.rrd"), "--summary", str(tmp_path / "o.json")]) == 0
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "o.rrd"), "--json"]) == 0
    assert [r["run"] for r in json.loads(capsys.readouterr().out)["runs"]] == ["oracle", "nominal", "adaptive"]
    reader = RecordingReader(tmp_path / "o.rrd")
    assert [f.name for f in flights_of_recording(reader)] == ["oracle", "nominal", "adaptive"]


def test_a_cut_off_recording_is_read_as_far_as_it_goes(flown: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    """A recording whose run was killed while writing it (no footer, its last message cut): inspect reads the whole
    messages and says that the rest is missing; Rerun's own notice about the missing footer is not printed."""
    whole = (flown / "c.rrd").read_bytes()
    (tmp_path / "cut.rrd").write_bytes(whole[: len(whole) // 2])
    capsys.readouterr()
    assert main(["inspect", str(tmp_path / "cut.rrd")]) == 0
    out, err = capsys.readouterr()
    assert "the recording is cut off" in out and "run nominal" in out
    assert "legacy" not in err and "RerunWarning" not in err
    assert RecordingReader(tmp_path / "cut.rrd").truncated_bytes > 0
    assert RecordingReader(flown / "c.rrd").truncated_bytes == 0


def test_plot_refuses_what_it_cannot_do_in_one_line(flown: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    from hexarotor.io.timeseries import TimeSeriesLog

    empty = TimeSeriesLog(tmp_path / "empty.parquet", 6)
    empty.close()  # a flight without a single logged step
    (tmp_path / "out" / FIGURES[0]).mkdir(parents=True)  # a folder where a figure would go
    for args, expected in ((["plot", str(tmp_path / "empty.parquet")], "nothing to plot"),
                           (["plot", str(flown / "a.parquet"), "--out", ""], "--out: an empty name"),
                           (["plot", str(flown / "a.parquet"), "--out", str(tmp_path / "out"), "--force"],
                            "is a folder where a figure goes")):
        capsys.readouterr()
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and expected in err, err
    assert not list((tmp_path).glob("empty-figures"))


def test_a_partial_log_left_by_a_killed_run_is_removed(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """`kill -9` during `run --log F` leaves `.F.PID.partial`: the next run writing F removes it (its process is
    gone) and says so; one of a process that still runs is kept."""
    import os

    dead = tmp_path / ".f.parquet.999999999.partial"
    alive = tmp_path / f".f.parquet.{os.getppid()}.partial"
    dead.write_bytes(b"x" * 1000)
    alive.write_bytes(b"y")
    assert main(["run", "hover", "--duration", "0.01", "--no-record", "--log", str(tmp_path / "f.parquet"),
                 "--summary", str(tmp_path / "s.json")]) == 0
    assert not dead.exists() and alive.exists() and (tmp_path / "f.parquet").exists()
    assert f"removed {dead}" in capsys.readouterr().err
