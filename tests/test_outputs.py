"""Results are never lost or corrupted: output paths are checked before the flight (one line, exit 2, nothing
written), two outputs never share a file, the run folder's name is safe, a failed write still shows the result."""

import errno
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hexarotor.cli import main as cli
from hexarotor.io import outputs
from hexarotor.io.json_text import json_text
from hexarotor.io.outputs import safe_folder_name, write_json


def fails_before_flight(capsys: pytest.CaptureFixture, *args: str) -> str:
    """Run the CLI; it must exit 2 with one line, before any flight (no table printed, no runs/ folder)."""
    assert cli.main(list(args)) == 2
    captured = capsys.readouterr()
    assert captured.out == "", "nothing may be flown or printed before the outputs are checked"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexarotor: ")
    assert not Path("runs").exists()
    return lines[0]


def test_summary_and_recording_in_one_file_is_refused(capsys: pytest.CaptureFixture) -> None:
    message = fails_before_flight(capsys, "run", "hover", "--duration", "0.1", "--summary", "out.rrd")
    assert "--summary" in message and ".rrd" in message
    assert not Path("out.rrd").exists()
    message = fails_before_flight(capsys, "run", "hover", "--duration", "0.1", "--summary", "same.json",
                                  "--rrd", "same.json")
    assert "same file" in message
    assert not Path("same.json").exists()
    # The same file under two spellings, with --force on an existing file.
    Path("kept.json").write_text("mine")
    fails_before_flight(capsys, "compare", "hover", "--duration", "0.1", "--summary", "kept.json", "--rrd",
                        "./sub/../kept.json", "--force")
    assert Path("kept.json").read_text() == "mine"


def test_unwritable_and_odd_output_paths_are_refused_before_the_flight(capsys: pytest.CaptureFixture) -> None:
    Path("folder").mkdir()
    cases = {
        ("--summary", "/sys/s.json"): "cannot write in /sys",
        ("--summary", "folder", "--force"): "is a folder",
        ("--rrd", "/dev/full", "--force", "--summary", "s.json"): "not a regular file",
        ("--rrd", "/sys/x.rrd", "--summary", "s.json"): "cannot write in /sys",
        ("--summary", "no/such/folder/s.json"): "does not exist",
        ("--summary", ""): "empty path",
    }
    for options, expected in cases.items():
        message = fails_before_flight(capsys, "run", "hover", "--duration", "0.1", *options)
        assert expected in message, (options, message)
    assert not Path("s.json").exists()


def test_a_plain_file_named_runs_is_refused(capsys: pytest.CaptureFixture) -> None:
    Path("runs").write_text("not a folder")
    assert cli.main(["run", "hover", "--duration", "0.1"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "runs" in captured.err and "not a folder" in captured.err
    assert Path("runs").read_text() == "not a folder"


def test_no_folder_is_created_for_a_run_that_never_started(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "flat.toml"
    bad.write_text('duration = 1.0\n[reference]\ntype = "hover"\n[vehicle]\ntilt_deg = 0.0\n'
                   'drag_coefficient = 0.0\n')  # flat and without yaw: rank 3
    assert cli.main(["run", str(bad)]) == 2
    assert "nor flat" in capsys.readouterr().err
    assert not Path("runs").exists()


@pytest.mark.parametrize(("name", "expected"), [
    ("../../../escaped", "escaped"),
    ("a\x00b", "a_b"),
    ("x" * 300, "x" * 80),
    ("..", "scenario"),
    ("/abs/path", "abs_path"),
    ("circle fault (δ=0.1)", "circle_fault_0.1"),
])
def test_folder_names_are_one_harmless_component(name: str, expected: str) -> None:
    assert safe_folder_name(name) == expected


def test_a_hostile_scenario_name_stays_inside_runs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for name in ("../../../escaped", "a\\u0000b", "n" * 300):
        scenario = tmp_path / "named.toml"
        scenario.write_text(f'name = "{name}"\nduration = 0.05\n[reference]\ntype = "hover"\n')
        assert cli.main(["run", str(scenario), "--no-record"]) == 0
    capsys.readouterr()
    made = sorted(p.name for p in Path("runs").iterdir())
    assert len(made) == 3 and all(Path("runs", m, "summary.json").is_file() for m in made)
    assert sorted(p.name for p in Path.cwd().iterdir()) == ["runs"]  # "runs/<stamp>-../../../escaped" was ./escaped
    assert all(len(m) <= 16 + 80 + 3 for m in made)


def test_a_failed_summary_write_still_prints_the_result(monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture) -> None:
    def disk_full(path: Path, data: bytes) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(outputs, "_write_bytes", disk_full)
    assert cli.main(["run", "hover", "--duration", "0.2", "--no-record", "--summary", "s.json"]) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert "could not write the summary to s.json" in line and "No space left on device" in line
    assert "position RMS [mm]" in captured.out  # the result table
    document = json.loads(captured.out[captured.out.index("\n{") + 1:])  # and the summary itself
    assert document["status"] == "completed" and document["steps"] == 200


def test_summary_is_replaced_atomically(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "s.json"
    target.write_text("previous result")
    real_replace = os.replace

    def crash(source, destination) -> None:
        raise OSError(errno.EIO, "I/O error")

    monkeypatch.setattr(outputs.os, "replace", crash)
    with pytest.raises(outputs.OutputWriteError):
        write_json(target, {"new": 1})
    assert target.read_text() == "previous result"
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]  # no temporary file left behind
    monkeypatch.setattr(outputs.os, "replace", real_replace)
    write_json(target, {"new": 1})
    assert json.loads(target.read_text()) == {"new": 1}


def test_json_text_writes_non_finite_numbers_as_null_at_any_depth() -> None:
    document = {"a": [math.inf, (math.nan, 1.5)], "b": {"c": -math.inf, "d": np.float64(math.inf)}, "e": "inf"}
    assert json.loads(json_text(document)) == {"a": [None, [None, 1.5]], "b": {"c": None, "d": None}, "e": "inf"}


def test_an_output_over_a_file_the_run_reads_is_refused_even_with_force(capsys: pytest.CaptureFixture) -> None:
    shipped = Path(__file__).resolve().parent.parent
    Path("frame.toml").write_text((shipped / "models" / "airframes" / "x500.toml").read_text())
    Path("s.toml").write_text('duration = 0.1\n[vehicle]\nairframe = "frame.toml"\n'
                              '[controller]\ntype = "geometric_cascade"\n'
                              '[reference]\ntype = "hover"\nposition = [0, 0, 1]\n')
    before = {name: Path(name).read_bytes() for name in ("s.toml", "frame.toml")}
    for args in (("--rrd", "s.toml"), ("--summary", "s.toml"), ("--summary", "./s.toml", "--no-record"),
                 ("--rrd", "frame.toml"), ("--summary", "frame.toml", "--no-record")):
        message = fails_before_flight(capsys, "run", "s.toml", "--force", *args)
        assert args[0] in message and "this command reads" in message, message
        message = fails_before_flight(capsys, "compare", "s.toml", "--allocations", "nominal", "--force", *args)
        assert "this command reads" in message, message
    assert cli.main(["model", "--vehicle", "frame.toml", "--mjcf", "frame.toml", "--force"]) == 2
    assert "--mjcf" in capsys.readouterr().err
    assert {name: Path(name).read_bytes() for name in before} == before
