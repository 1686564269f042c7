"""The command line: exit codes, JSON summaries, one-line errors, nothing overwritten."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hexarotor.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
SUMMARY_KEYS = {"scenario", "allocation", "duration_s", "steps", "wall_time_s", "diverged", "events", "metrics"}
METRIC_KEYS = {
    "position_rms_m", "position_max_m", "attitude_rms_deg", "post_fault_position_rms_m", "post_fault_position_max_m",
    "post_fault_axis_rms_m", "final_position_rms_m", "max_thrust_n", "saturated_fraction", "effectiveness_true",
    "effectiveness_estimate",
}


def hexarotor(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexarotor", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_run_writes_a_summary_in_a_new_output_folder(tmp_path: Path) -> None:
    done = hexarotor("run", "circle_fault", "--duration", "13", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    summaries = list((tmp_path / "runs").glob("*-circle_fault/summary.json"))
    assert len(summaries) == 1 and str(summaries[0].relative_to(tmp_path)) in done.stdout
    summary = json.loads(summaries[0].read_text())
    assert SUMMARY_KEYS <= summary.keys() and METRIC_KEYS <= summary["metrics"].keys()
    assert summary["steps"] == 13000 and summary["allocation"] == "adaptive" and summary["diverged"] is False
    assert any(e["kind"] == "fault_start" and e["time_s"] == 12.0 for e in summary["events"])
    # A second run gets its own folder: nothing is overwritten.
    assert hexarotor("run", "circle_fault", "--duration", "1", cwd=tmp_path).returncode == 0
    assert len(list((tmp_path / "runs").glob("*/summary.json"))) == 2


def test_bad_scenario_exits_2_with_one_line_and_no_traceback(tmp_path: Path) -> None:
    bad = write(tmp_path / "bad.toml", 'duration = 5\n[reference]\ntype = "hover"\n[[faults]]\nrotors = [9]\n'
                'effectiveness = 0.5\nstart = 1\n')
    done = hexarotor("run", str(bad), cwd=tmp_path)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert lines == [f"hexarotor: {bad}: faults[1].rotors[0]: must be a rotor number 1 to 6 (the vehicle has 6 "
                     "rotors), got 9"]
    assert not (tmp_path / "runs").exists()


def test_missing_file_and_bad_options_exit_2(tmp_path: Path) -> None:
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert main(["run", "hover", "--allocation", "magic"]) == 2
    assert main(["run", "hover", "--duration", "-1"]) == 2
    assert main(["compare", "hover", "--allocations", "nominal,magic"]) == 2
    assert main(["model", "--tilt-deg", "120"]) == 2
    assert main(["bench", "--repeats", "0"]) == 2


def test_existing_summary_is_not_overwritten_without_force(tmp_path: Path) -> None:
    target = write(tmp_path / "mine.json", "precious")
    assert main(["run", "hover", "--duration", "0.1", "--summary", str(target)]) == 2
    assert target.read_text() == "precious"
    assert main(["run", "hover", "--duration", "0.1", "--summary", str(target), "--force"]) == 0
    assert json.loads(target.read_text())["scenario"] == "hover"


def test_divergence_exits_3_and_keeps_the_run(tmp_path: Path) -> None:
    text = ('duration = 5\n[simulation]\ndivergence_limit = 0.5\n[initial]\nposition = [0, 0, 1]\n'
            '[reference]\ntype = "hover"\nposition = [0, 0, 1]\n[allocation]\ntype = "nominal"\n'
            '[[faults]]\nrotors = [1, 2]\neffectiveness = 0.0\nstart = 1.0\n')
    scenario = write(tmp_path / "lose_two.toml", text)
    summary_path = tmp_path / "s.json"
    done = hexarotor("run", str(scenario), "--summary", str(summary_path), cwd=tmp_path)
    assert done.returncode == 3, done.stderr
    summary = json.loads(summary_path.read_text())
    assert summary["diverged"] is True and summary["status"] == "diverged"
    diverged = [e for e in summary["events"] if e["kind"] == "diverged"]
    assert len(diverged) == 1 and "exceeds the limit of 0.5 m" in diverged[0]["message"]
    assert 1.0 < diverged[0]["time_s"] < 5.0
    assert summary["steps"] == round(diverged[0]["time_s"] * 1000) + 1  # logged up to and including that step


def test_compare_writes_one_summary_per_allocation(tmp_path: Path) -> None:
    path = tmp_path / "c.json"
    assert main(["compare", "circle_fault", "--duration", "13", "--summary", str(path)]) == 0
    document = json.loads(path.read_text())
    assert [r["allocation"] for r in document["runs"]] == ["nominal", "adaptive", "oracle"]
    assert all(SUMMARY_KEYS <= r.keys() for r in document["runs"])


@pytest.mark.slow
def test_compare_flies_every_controller_with_every_allocator(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "c.json"
    # (exit 3: backstepping's vehicle tumbles from 3 m into the floor, and crashes there)
    assert main(["compare", "pitch_flip", "--duration", "4", "--controllers", "backstepping,geometric",
                 "--allocations", "nominal,robust", "--summary", str(path), "--no-record"]) == 3
    runs = json.loads(path.read_text())["runs"]
    assert [r["status"] for r in runs] == ["crashed", "crashed", "completed", "completed"]
    assert [(r["controller"], r["allocation"]) for r in runs] == [
        ("backstepping", "nominal"), ("backstepping", "robust"), ("geometric", "nominal"), ("geometric", "robust")]
    assert "backstepping-nominal" in capsys.readouterr().out
    singular = [[e["kind"] for e in r["events"] if e["kind"] == "euler_singularity"] for r in runs]
    assert singular[0] and singular[1]  # backstepping's vehicle passes pitch ±90° as it tumbles
    assert runs[2]["controller_settings"] == {"k1": [2.0] * 3, "k2": [8.0] * 3, "k3": [6.0] * 3, "k4": [0.6] * 3}
    assert main(["compare", "hover", "--controllers", "geometric,magic"]) == 2
    assert main(["compare", "hover", "--controllers", ""]) == 2
    assert main(["run", "hover", "--controller", "magic"]) == 2


@pytest.mark.slow
def test_every_shipped_scenario_flies_with_the_other_controllers() -> None:
    """Each shipped scenario for 0.3 s with the geometric and the impedance controller (backstepping flies them
    elsewhere), batched by vehicle: they log the same error columns, so one kernel to compile per vehicle."""
    from hexarotor.engine import BatchFlight
    from hexarotor.scenario.build import build_model_for, build_simulation
    from hexarotor.scenario.parse import load_scenario, shipped_scenarios

    groups: dict[tuple, list] = {}
    flat = 0
    for name in shipped_scenarios():
        base = load_scenario(name)
        if base.controller in ("geometric_cascade", "open_loop", "px4"):  # flat: the fully actuated ones refuse it
            flat += 1
            continue
        for controller in ("geometric", "impedance"):
            scenario = base.with_controller(controller).with_duration(0.3)
            groups.setdefault((scenario.airframe, scenario.vehicle, scenario.timestep, scenario.integrator),
                              []).append(scenario)
    flown = 0
    for scenarios in groups.values():
        model = build_model_for(scenarios[0])
        results = BatchFlight([build_simulation(s, model) for s in scenarios]).run()
        assert [r.status for r in results] == ["completed"] * len(scenarios), [s.name for s in scenarios]
        flown += len(scenarios)
    assert flown == 2 * (len(shipped_scenarios()) - flat) and flat >= 6


def test_model_json(capsys: pytest.CaptureFixture) -> None:
    assert main(["model", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["B"]) == 6 and all(len(row) == 6 for row in report["B"])
    assert report["hover_thrust_n"] == pytest.approx([4.7947] * 6, abs=1e-4)
    assert report["condition_number_normalized"] == pytest.approx(1.33, abs=0.01)  # docs/equations.md: 1.33 at 47°
    assert report["effectiveness_floor"] == pytest.approx([0.47947] * 6, abs=1e-5)
    assert main(["model", "--tilt-deg", "30", "--arm-length", "0.3"]) == 0
    assert "condition number" in capsys.readouterr().out


def test_model_reports_an_underactuated_geometry_with_its_rank(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture) -> None:
    assert main(["model", "--tilt-deg", "0", "--json"]) == 0  # the thesis hexarotor untilted: a flat PNPNPN one
    report = json.loads(capsys.readouterr().out)
    assert report["rank"] == 4 and report["flat"] and not report["fully_actuated"]
    assert report["actuation_problem"] is None and report["single_rotor_loss"] is None
    assert report["actuated_axes"] == ["Fz", "Mx", "My", "Mz"] and report["acai_rows"] == report["actuated_axes"]
    assert report["acai"] > 0 and report["acai_rotor_loss"] == [0.0] * 6  # PNPNPN: no single loss is controllable
    assert main(["model", "--tilt-deg", "0.1"]) == 0
    assert "badly conditioned" in capsys.readouterr().out
    no_yaw = write(tmp_path / "noyaw.toml", 'name = "noyaw"\n[body]\nmass = 1.0\ninertia = [0.01, 0.01, 0.02]\n'
                   '[defaults]\ntorque_ratio = 0.0\n[ring]\ncount = 4\nradius = 0.2\nspin = ["ccw", "cw"]\n')
    assert main(["model", "--vehicle", str(no_yaw), "--json"]) == 0  # flat, but no drag torque: no yaw axis
    report = json.loads(capsys.readouterr().out)
    assert report["actuated_axes"] == ["Fz", "Mx", "My"] and "nor flat" in report["actuation_problem"]


def test_model_reports_the_acai_of_every_pair_and_refuses_pairs_of_one_rotor(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["model", "--vehicle", "hexarotor_ppnnpn", "--pairs", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [p["rotors"] for p in report["acai_rotor_pair_loss"]][:3] == [[1, 2], [1, 3], [1, 4]]
    assert len(report["acai_rotor_pair_loss"]) == 15
    assert main(["model", "--vehicle", "hexarotor_ppnnpn"]) == 0
    out = capsys.readouterr().out
    assert "ACAI" in out and "0.7209" in out and "-0.2144" in out
    single = write(tmp_path / "one.toml", 'name = "one"\n[body]\nmass = 0.5\ninertia = [0.01, 0.01, 0.01]\n'
                   '[[rotor]]\nposition = [0.0, 0.0, 0.1]\nspin = "ccw"\n')
    assert main(["model", "--vehicle", str(single), "--pairs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--pairs: one has 1 rotor; a pair needs at least 2" in err[0]


def test_model_reports_the_exact_hover_after_a_loss_and_the_acai_on_chosen_axes(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Issue 31 on Giribet et al.'s hexacopter: every loss hovers with 0.137896 N (the table's 0.14), the thrusts at
    the optimum in the JSON; the text prints the ACAI on Fz Mx My Mz under the six-axis one, and `--axes` gives the
    index on any subset of axes (a bad one: one line naming --axes, exit 2)."""
    from test_feasibility import GIRIBET_OPTIMUM, giribet_table

    table = write(tmp_path / "giribet.toml", giribet_table())
    assert main(["model", "--vehicle", str(table), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for r in report["single_rotor_loss"]:
        assert r["feasible"] and r["working_margin_n"] == pytest.approx(GIRIBET_OPTIMUM, abs=1e-7)
        assert r["margin_n"] == r["working_margin_n"] and len(r["thrust_n"]) == 6 and r["thrust_n"][r["rotor"] - 1] == 0
    assert report["acai_rows"] == ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
    assert report["acai_rotor_loss"] == pytest.approx([-0.2376] * 6, abs=5e-5)
    flat = report["acai_flat"]
    assert flat["acai_rows"] == ["Fz", "Mx", "My", "Mz"] and flat["acai_rotor_loss"] == pytest.approx([0.0399] * 6,
                                                                                                     abs=5e-5)
    assert main(["model", "--vehicle", str(table), "--axes", "Mz,Fz, My,Mx", "--json"]) == 0  # any order
    chosen = json.loads(capsys.readouterr().out)
    assert chosen["acai_rows"] == flat["acai_rows"] and chosen["acai_flat"] is None
    assert chosen["acai"] == flat["acai"] and chosen["acai_rotor_loss"] == flat["acai_rotor_loss"]
    assert main(["model", "--vehicle", str(table)]) == 0
    out = capsys.readouterr().out.splitlines()
    at = next(i for i, line in enumerate(out) if line.startswith("ACAI on Fz Mx My Mz"))
    assert out[at - 2].startswith("  after the total loss of rotor") and "-0.2376" in out[at - 1]
    assert out[at].endswith(": 1.4919") and out[at + 2].split() == ["0.0399"] * 6
    assert [line.split()[5] for line in out if line.strip().startswith(tuple("123456")) and "yes" in line] == \
        ["0.14"] * 6
    assert main(["model", "--vehicle", "quadrotor_x"]) == 0  # flat: its own axes, no second line
    assert "ACAI on" not in capsys.readouterr().out
    assert main(["model", "--vehicle", "quadrotor_x", "--axes", "Fz", "--json"]) == 0
    thrust_only = json.loads(capsys.readouterr().out)
    top = 4 * thrust_only["max_thrust_n"][0] - 2.0 * 9.81  # thrust alone: hover inside [0, 4 T_max]
    assert thrust_only["acai_rows"] == ["Fz"] and thrust_only["acai"] == pytest.approx(top, abs=1e-9)
    for axes, expected in (("Fz,Fq", "--axes: unknown Fq (allowed: a comma-separated list of Fx, Fy, Fz, Mx, My, "
                                     "Mz)"), ("Fz,Fz", "--axes: Fz listed twice"), (",", "--axes: empty"),
                           ("fz", "--axes: unknown fz"), ("Fz,,Mx", "--axes: an empty entry in 'Fz,,Mx'")):
        assert main(["model", "--axes", axes]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0], err
    assert main(["model", "--axes", "Fz", "--mjcf", str(tmp_path / "v.xml")]) == 2
    assert "--axes: only with the report" in capsys.readouterr().err
    # an axis no rotor acts on is said to be one (its ACAI is 0 at best), an actuated one is not
    assert main(["model", "--vehicle", "quadrotor_x", "--axes", "Fx,Fz"]) == 0
    assert "(Fx is not actuated: no rotor acts on it" in capsys.readouterr().out
    assert main(["model", "--vehicle", "quadrotor_x", "--axes", "Fz,Mx"]) == 0
    assert "not actuated" not in capsys.readouterr().out


def test_list_shows_every_shipped_scenario(capsys: pytest.CaptureFixture) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("hover", "circle", "gains_low", "gains_high", "attitude_recovery", "euler_singularity",
                 "circle_fault", "circle_fault_ideal"):
        assert name in out


@pytest.mark.slow
def test_bench_reports_the_documented_fields(capsys: pytest.CaptureFixture) -> None:
    assert main(["bench", "--duration", "0.3", "--repeats", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["physics_steps"] == 300 and report["repeats"] == 1
    for key in ("raw_step_us", "closed_loop_step_us", "throughput_ratio", "recorded_step_us", "recording_overhead"):
        assert math.isfinite(report[key]) and report[key] > -1, key


def test_commands_refuse_vehicles_and_durations_they_cannot_fly(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture) -> None:
    sideways = write(tmp_path / "sideways.toml", 'duration = 1\n[reference]\ntype = "hover"\n[vehicle]\n'
                     'tilt_deg = 0.0\ndrag_coefficient = 0.0\n')
    flat = write(tmp_path / "flat.toml", 'duration = 1\n[reference]\ntype = "hover"\n[controller]\n'
                 'type = "backstepping"\n[vehicle]\nairframe = "quadrotor_x"\n')
    cases = {
        ("run", str(sideways)): "sideways.toml: vehicle: the allocation matrix has rank 3 < 6: the vehicle is not "
                                "fully actuated, nor flat",
        ("run", str(flat)): "flat.toml: controller.type: 'backstepping' needs a fully actuated vehicle (rank 6)",
        ("run", "hover", "--vehicle", "quadrotor_x", "--controller", "geometric"):
            "controller.type: 'geometric' needs a fully actuated vehicle",
        ("model", "--arm-length", "inf"): "--arm-length: must be a number in [0.01, 1000] m, got inf",
        ("bench", "--duration", "0.0001"): "--duration: 0.0001 s is shorter than one control period",
        ("run", "hover", "--allocation", ""): "--allocation: unknown allocation ''",
        ("run", "hover", "--duration", "0.0005"): "--duration: 0.0005 s is shorter than one control period",
    }
    for args, expected in cases.items():
        assert main(list(args)) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and expected in err[0], (args, err)
    assert not Path("runs").exists()


def test_an_inertia_on_the_triangle_boundary_flies(tmp_path: Path) -> None:
    thin = write(tmp_path / "thin.toml", 'duration = 0.05\n[reference]\ntype = "hover"\n[vehicle]\n'
                 'inertia = [0.01, 0.01, 0.02]\n')
    assert main(["run", str(thin), "--no-record", "--summary", str(tmp_path / "s.json")]) == 0


def test_summary_keeps_the_first_events_of_each_kind_and_counts_the_rest(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from conftest import KeepLog

    from hexarotor.engine import events
    from hexarotor.io.summary import run_summary
    from hexarotor.scenario.build import build_simulation
    from hexarotor.scenario.parse import load_scenario

    monkeypatch.setattr(events, "MAX_PER_KIND", 3)
    # Long arms make the allocation saturate on and off all the time.
    scenario = write(tmp_path / "long_arms.toml", 'duration = 3\n[vehicle]\narm_length = 100.0\n'
                     '[reference]\ntype = "circle"\n')
    keep = KeepLog()
    flown = load_scenario(str(scenario))
    result = build_simulation(flown).run([keep])
    summary = run_summary(flown, result)
    kinds = [e["kind"] for e in summary["events"]]
    every = [e.kind for e in keep.events]  # what the recording receives: everything
    assert every.count("saturation_start") > 3
    for kind in set(every):
        assert kinds.count(kind) == min(3, every.count(kind))
        assert summary["events_omitted"].get(kind, 0) == every.count(kind) - kinds.count(kind)
    assert kinds[-1] == "run_end"


def _options():
    """(command, action) of every option and positional argument of every subcommand."""
    import argparse

    from hexarotor.cli.main import _parser

    def walk(parser, prefix):
        commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        for name, sub in commands.choices.items():
            for action in sub._actions:
                if isinstance(action, argparse._SubParsersAction):  # a command of commands (`px4 replay`)
                    yield from walk(sub, f"{prefix}{name} ")
                if not isinstance(action, argparse._HelpAction):
                    yield f"{prefix}{name}", action

    yield from walk(_parser(), "")


def test_every_option_states_its_default_and_every_argument_has_help() -> None:
    missing = [(name, a.option_strings or a.dest) for name, a in _options()
               if not a.help or (a.option_strings and "default" not in a.help)]
    assert not missing, missing


def test_no_silent_abbreviation_and_negative_numbers_are_values(capsys: pytest.CaptureFixture) -> None:
    assert main(["run", "hover", "--dur", "1"]) == 2
    assert "unrecognized arguments: --dur" in capsys.readouterr().err
    # "-1e-3" is the option's value (then refused by its range), never a missing argument
    for args, expected in ((["run", "hover", "--duration", "-1e-3"], "--duration: -0.001 is out of range"),
                           (["model", "--tilt-deg", "-1e-3"], "--tilt-deg: must be a number in [0, 90)"),
                           (["model", "--arm-length", "-inf"], "--arm-length")):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert expected in err and "expected one argument" not in err, err


def test_list_names_the_shipped_campaigns_too(capsys: pytest.CaptureFixture) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    campaigns = out.split("campaigns (hexarotor campaign NAME):")[1].split("\nairframes (")[0]
    assert "physics_faults" in campaigns and "allocators" in campaigns and "runs ×" in campaigns


def test_resume_needs_only_the_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from test_campaign import CAMPAIGN, rows_of, write

    path = write(tmp_path, CAMPAIGN.replace("runs = 6", "runs = 4"))
    assert main(["campaign", str(path), "--workers", "1", "--runs", "2", "--out", str(tmp_path / "a")]) == 0
    assert main(["campaign", str(path), "--workers", "1", "--runs", "2", "--out", str(tmp_path / "b")]) == 0
    (tmp_path / "a" / "statistics.json").unlink()
    (tmp_path / "a" / "shards" / "shard-000000.parquet").unlink()
    capsys.readouterr()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    import os

    here = os.getcwd()
    os.chdir(elsewhere)  # the manifest holds the file's absolute path
    try:
        assert main(["campaign", "--workers", "1", "--resume", str(tmp_path / "a")]) == 0, capsys.readouterr().err
        assert rows_of(tmp_path / "a") == rows_of(tmp_path / "b")
        assert (tmp_path / "a" / "statistics.json").exists()
        assert main(["campaign", "--runs", "3", "--resume", str(tmp_path / "a")]) == 2  # given and different
        assert "its campaign has 2 runs, not 3: give --runs 2" in capsys.readouterr().err
        assert main(["campaign", "--workers", "1"]) == 2
        assert "--resume DIR" in capsys.readouterr().err
    finally:
        os.chdir(here)


def test_the_summary_and_log_say_what_was_flown(tmp_path, capsys) -> None:
    """An open-loop flight has no allocation (its schedule commands the rotors): the table, the summary and the
    Parquet log's metadata say `open_loop`, not the scenario's default allocation; and a gain the controller derives
    from the vehicle (geometric_cascade's defaults) is in the summary with the value flown, not null."""
    import pyarrow.parquet as pq

    summary, log = tmp_path / "s.json", tmp_path / "f.parquet"
    assert main(["run", "x500_motor_steps", "--no-record", "--duration", "0.05", "--summary", str(summary),
                 "--log", str(log)]) == 0
    table = capsys.readouterr().out
    document = json.loads(summary.read_text())
    assert document["allocation"] == "open_loop" and document["allocation_settings"] == {}
    assert "open_loop" in table and "adaptive" not in table
    assert json.loads(pq.read_schema(log).metadata[b"hexarotor"])["allocation"] == "open_loop"
    assert main(["run", "x500_hover", "--no-record", "--duration", "0.05", "--summary", str(summary), "--force"]) == 0
    settings = json.loads(summary.read_text())["controller_settings"]
    mass, inertia = 2.0, 0.0216667  # the x500's m and smallest principal moment
    assert settings["kx"] == pytest.approx([mass * 3.0**2] * 3)
    assert settings["kv"] == pytest.approx([2 * 3.0 * mass] * 3)
    assert settings["k_rotation"] == pytest.approx(15.0**2 * inertia)
    assert None not in (settings["c1"], settings["c2"], *settings["k_rate"])
