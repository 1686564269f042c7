"""Inputs found by a hostile check of the command line (about 400 cases tried): each one must give exactly one
line `hexarotor: …` and exit code 2, with no traceback, no hang and nothing written."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hexarotor.cli.main import main

HOVER = 'duration = 0.05\n[reference]\ntype = "hover"\n'
HUGE = "1" + "0" * 400  # TOML integers are unbounded


def one_line_error(capsys: pytest.CaptureFixture, *args: str) -> str:
    assert main(list(args)) == 2, args
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexarotor: "), (args, captured.err)
    assert captured.out == ""
    assert not Path("runs").exists()
    return lines[0]


@pytest.mark.parametrize(("extra", "expected"), [
    (f"[initial]\nposition = [{HUGE}, 0, 0]\n", "initial.position[0]: 1000"),
    ("[controller]\nk1 = 1e300\n", "controller.k1: 1e+300 is out of range"),
    ('[vehicle]\nairframe = "x500"\n[controller]\nkx = 1e300\n', "controller.kx: 1e+300 is out of range"),
    ("[allocation]\ngain = 1e300\n", "allocation.gain: 1e+300 is out of range"),
    ('[controller]\ntype = "open_loop"\ntimes = [0.0, 0.2]\nthrusts = [[1, 1, 1, 1, 1, 1], [2, 2, 2, 2, 2, 2]]\n',
     "controller.times: 1 row(s) from 0.2 s on start after the flight's last control step (0.049 s"),
    (f"[simulation]\nseed = {HUGE}\n", "simulation.seed: 1000"),
    (f"[simulation]\nseed = -{HUGE}\n", "simulation.seed: -1000"),
    (f"[[faults]]\nrotors = [1]\neffectiveness = {HUGE}\nstart = 0\n", "faults[1].effectiveness"),
    (f"[[faults]]\nrotors = [1]\neffectiveness = 0.5\nstart = 0\nend = {HUGE}\n", "faults[1].end"),
    ("[simulation]\ntimestep = 5e-324\n", "simulation.timestep"),
    ("[simulation]\ntimestep = 1e-300\n", "simulation.timestep"),
    ("[simulation]\ntimestep = 0.1\ncontrol_rate = 1e-5\n", "simulation.control_rate"),
    ("[[faults]]\nrotors = [1]\neffectiveness = 0.5\nstart = 1.7e308\nramp = 1.7e308\n", "faults[1].start"),
    ("faults = [1, 2]\n", "faults[1]: must be a table (a [[faults]] entry)"),
    ('"fo\\no" = 1\n', "fo\\no: unknown key"),
    ('[vehicle]\n"ma\\u001b[2Jss" = 1\n', "vehicle.ma\\x1b[2Jss: unknown key"),
    ("[reference]\n" * 0 + "a = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    # issue 9's keys (a second hostile check): a believed vehicle that cannot exist, time constants the control
    # rate cannot resolve, weights that overflow the solver
    ("[model_error]\nmass_scale = 1e-12\n", "model_error.mass_scale: the believed vehicle: must be a number ≥"),
    ("[model_error]\ninertia_scale = 1e-12\n", "model_error.inertia_scale: the believed vehicle"),
    ("[model_error]\ntilt_error_deg = 45\n", "model_error.tilt_error_deg: the believed vehicle: must be a number in"),
    ("[vehicle]\ntilt_deg = 45\n[model_error]\ntilt_error_deg = -44.9\n",
     "model_error.tilt_error_deg: the believed vehicle: the allocation matrix is badly conditioned"),
    ("[vehicle]\narm_length = 0.1\n[model_error]\narm_length_error = -0.1\n", "model_error.arm_length_error"),
    ("[model_error]\ncenter_of_mass_offset = [0, 0, 1e300]\n", "model_error.center_of_mass_offset[2]"),
    ('[allocation]\ntype = "rls"\nforgetting_time = 1e-6\n', "allocation.forgetting_time: 1e-06 s is shorter"),
    ('[allocation]\ntype = "rls"\nfilter_time = 1e-300\n', "allocation.filter_time"),
    ('[allocation]\ntype = "fdi"\nfilter_time = 1e-6\n', "allocation.filter_time"),
    ('[allocation]\ntype = "constrained"\nyaw_weight = 1e-200\n', "allocation.yaw_weight"),
    ('[allocation]\ntype = "rls"\ninitial_covariance = 1e300\n', "allocation.initial_covariance"),
])
def test_hostile_scenario_values(tmp_path: Path, capsys: pytest.CaptureFixture, extra: str, expected: str) -> None:
    text = (extra + HOVER) if extra.startswith(("faults =", '"fo', "a = ")) else (HOVER + extra)
    path = tmp_path / "hostile.toml"
    path.write_text(text)
    assert expected in one_line_error(capsys, "run", str(path), "--no-record")


@pytest.mark.parametrize(("args", "expected"), [
    (("run", "hover", "--duration", "1e308"), "--duration"),
    (("run", "hover", "--duration", "1e300"), "--duration"),
    (("compare", "hover", "--no-record", "--duration", "1e308"), "--duration"),
    (("bench", "--duration", "1e308", "--repeats", "1"), "--duration"),
    (("bench", "--repeats", "99999999999999999999999"), "--repeats"),
    (("run", "a" * 300 + ".toml"), "File name too long"),
    (("run", "hover", "--summary", "a" * 300 + ".json"), "File name too long"),
    (("run", "hover", "--summary", "out.json/"), "names a folder"),
    (("run", "hover", "--connect", "rerun+http://[::1/proxy"), "is not a viewer address"),
    (("run", "a\nb.toml"), "a\\nb.toml"),
    (("run", "hover", "--duration", "abc"), "run: argument --duration: invalid float value"),
    (("run",), "run: the following arguments are required: scenario"),
    ((), "the following arguments are required: command"),
    (("fly",), "invalid choice: 'fly'"),
    (("model", "--mass", "3"), "unrecognized arguments: --mass 3"),
    (("compare", "hover", "--allocations", "adaptive,adaptive"), "--allocations: adaptive listed twice"),
    (("compare", "hover", "--allocations", ","), "--allocations: empty"),
    (("run", "/dev/null"), "not a regular file"),
    (("run", "."), "not a regular file"),
])
def test_hostile_command_lines(capsys: pytest.CaptureFixture, args: tuple[str, ...], expected: str) -> None:
    assert expected in one_line_error(capsys, *args)


def test_spawn_without_a_display_is_refused_before_the_flight(capsys: pytest.CaptureFixture,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert "--spawn: no display" in one_line_error(capsys, "run", "hover", "--spawn")


def test_a_deleted_working_folder_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    gone = tmp_path / "gone"
    gone.mkdir()
    os.chdir(gone)
    gone.rmdir()
    assert "working folder no longer exists" in one_line_error(capsys, "run", "hover", "--no-record")


def test_a_dangling_runs_link_is_refused_and_does_not_hang(tmp_path: Path) -> None:
    (tmp_path / "runs").symlink_to("/nonexistent/x")
    done = subprocess.run([sys.executable, "-m", "hexarotor", "run", "hover", "--duration", "0.05", "--no-record"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "broken link" in done.stderr


def test_a_bare_shipped_name_means_the_shipped_scenario(capsys: pytest.CaptureFixture) -> None:
    Path("hover").write_text("not toml at all = = =")
    assert main(["run", "hover", "--duration", "0.05", "--no-record", "--summary", "s.json"]) == 0
    assert main(["run", "./hover", "--no-record"]) == 2
    assert "hexarotor: hover: not valid TOML" in capsys.readouterr().err


def test_a_flight_stopped_at_its_first_step_reports_no_made_up_zeros(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "far.toml"
    path.write_text(HOVER + "[initial]\nvelocity = [1e300, 0, 0]\n")
    assert main(["run", str(path), "--no-record", "--summary", "s.json"]) == 3
    import json

    summary = json.loads(Path("s.json").read_text())
    assert summary["steps"] == 0 and summary["metrics"]["position_rms_m"] is None
    assert summary["metrics"]["final_position_rms_m"] is None and summary["metrics"]["max_thrust_n"] is None
    assert summary["events"][-1]["message"].endswith("no control step was logged")
    assert main(["bench", "--scenario", str(path), "--repeats", "1", "--no-record"]) == 2
    assert "nothing to time" in capsys.readouterr().err


def test_a_summary_is_as_readable_as_any_new_file(tmp_path: Path) -> None:
    assert main(["run", "hover", "--duration", "0.05", "--no-record", "--summary", "s.json"]) == 0
    mask = os.umask(0)
    os.umask(mask)
    assert Path("s.json").stat().st_mode & 0o777 == 0o666 & ~mask


def test_mujoco_warnings_become_events_not_stderr(capfd: pytest.CaptureFixture,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    # The testbed's own checks stop a diverging flight before MuJoCo sees a bad value; to reach MuJoCo's warning,
    # the physics step itself is made to meet a NaN velocity at t = 0.2 s.
    import mujoco

    from hexarotor.engine import codegen as engine
    from hexarotor.scenario.build import build_simulation
    from hexarotor.scenario.parse import load_scenario

    real_step = mujoco.mj_step  # a batch of one steps an MjData with mj_step (from Python, here)

    def step_into_nan(model, data) -> None:
        if data.time >= 0.2:
            data.qvel[0] = float("nan")
        real_step(model, data)

    monkeypatch.setattr(engine, "FAST_SINGLE", False)  # numba's stepping would call MuJoCo's C mj_step itself
    monkeypatch.setattr(mujoco, "mj_step", step_into_nan)
    before = mujoco.get_mju_user_warning()  # None, or dm_control's handler once it has been imported
    result = build_simulation(load_scenario("hover").with_duration(1.0)).run()
    captured = capfd.readouterr()
    assert "WARNING" not in captured.err and not Path("MUJOCO_LOG.TXT").exists()
    warnings = [e for e in result.events if e.kind == "mujoco_warning"]
    assert warnings and "Nan, Inf or huge value in QVEL" in warnings[0].message
    assert warnings[0].time_s == pytest.approx(0.2, abs=2e-3) and result.status == "diverged"
    assert mujoco.get_mju_user_warning() == before  # the previous handler is back after the run


def test_messages_say_what_is_allowed_in_the_words_of_the_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Issue 23, item 11: each message names what is allowed exactly as a user writes it."""
    cases = (
        ("[simulation]\nseed = -1\n", "must be an integer in [0, 9223372036854775807]"),
        ("[[faults]]\nrotorz = [1]\n", "faults[1].rotorz: unknown key (allowed here: type, rotors,"),
        ("[controller]\ngainz = 1\n", "controller.gainz: unknown key (allowed here: type, "),
    )
    for extra, expected in cases:
        path = tmp_path / "s.toml"
        path.write_text(HOVER + extra)
        message = one_line_error(capsys, "run", str(path))
        assert expected in message, message
    message = one_line_error(capsys, "run", "hover", "--duration", "0.1", "--summary", "/proc/version", "--force")
    assert "No such file" not in message and "takes no new files" in message, message


def test_numbers_are_shown_without_a_negative_zero_or_a_window_longer_than_the_flight(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    import re

    from hexarotor.io.number_text import fixed as _fixed

    assert [_fixed(v, spec) for v, spec in ((-0.001, ".2f"), (-0.0, "+.2f"), (-0.006, ".2f"), (-1e-9, ">8.3f"))] == [
        "0.00", "+0.00", "-0.01", "   0.000"]
    assert main(["model"]) == 0
    report = capsys.readouterr().out
    assert not re.search(r"-0\.0+(?![0-9])", report), report
    assert main(["run", "hover", "--duration", "1", "--no-record", "--summary", str(tmp_path / "s.json")]) == 0
    table = capsys.readouterr().out
    assert re.search(r"last 5 s RMS \[mm\] +—", table), table
    import json

    summary = json.loads((tmp_path / "s.json").read_text())
    assert "flown 1 s" in summary["events"][-1]["message"] and "last 5 s" not in summary["events"][-1]["message"]


def test_a_rotor_at_the_centre_of_mass_builds_and_refuses_an_arm_length(tmp_path, capsys) -> None:
    """A rotor on the centre of mass has no arm: its model compiles (no arm is drawn for it, where MuJoCo refused a
    capsule of zero length with its own message), and `--arm-length` is one line naming the option (it was a
    ZeroDivisionError)."""
    rotors = "".join(f'[[rotor]]\nposition = {p}\nspin = "{s}"\n' for p, s in (
        ("[0.25, 0.0, 0.0]", "ccw"), ("[0.0, 0.25, 0.0]", "cw"), ("[-0.25, 0.0, 0.0]", "ccw"),
        ("[0.0, -0.25, 0.0]", "cw"), ("[0.0, 0.0, 0.0]", "cw")))
    (tmp_path / "central.toml").write_text("[body]\nmass = 2.0\ninertia = [0.02, 0.02, 0.04]\n" + rotors)
    assert main(["model", "--vehicle", str(tmp_path / "central.toml")]) == 0
    capsys.readouterr()
    assert main(["model", "--vehicle", str(tmp_path / "central.toml"), "--arm-length", "0.3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hexarotor: --arm-length: ") and "rotor 5 at the centre of mass" in err
    assert err.count("\n") == 1
