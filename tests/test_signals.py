"""SIGTERM and SIGHUP (timeout, a batch scheduler, docker stop) stop a flight like Ctrl-C: at the next step
boundary, with the summary written and the recording closed; a second Ctrl-C adds nothing; a stop during start-up
is one line, not a traceback."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_recording import Recorded, assert_closed


def start_long_run(folder: Path, *options: str) -> tuple[subprocess.Popen, Path, Path]:
    rrd, summary = folder / "long.rrd", folder / "long.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "hexarotor", "run", "circle_fault", "--duration", "3600", "--rrd", str(rrd),
         "--full-rate", "--summary", str(summary), *options], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while (not rrd.exists() or rrd.stat().st_size < 1_000_000) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert process.poll() is None, process.communicate()
    return process, rrd, summary


@pytest.mark.parametrize(("signum", "code", "status", "reason"), [
    (signal.SIGINT, 130, "interrupted", "stopped by the user (Ctrl-C)"),
    (signal.SIGTERM, 143, "terminated", "stopped by SIGTERM"),
    (signal.SIGHUP, 129, "terminated", "stopped by SIGHUP"),
])
def test_a_stop_signal_keeps_the_summary_and_closes_the_recording(tmp_path: Path, signum: int, code: int,
                                                                  status: str, reason: str) -> None:
    process, rrd, summary_path = start_long_run(tmp_path)
    process.send_signal(signum)
    _out, err = process.communicate(timeout=120)
    assert process.returncode == code, err
    assert "Traceback" not in err
    assert_closed(rrd)
    summary = json.loads(summary_path.read_text())
    assert summary["status"] == status and 0 < summary["steps"] < 3_600_000
    assert [e["message"] for e in summary["events"] if e["kind"] == status] == [reason]
    recorded = Recorded(rrd)
    assert recorded.rows("/runs/adaptive/plots/position") == summary["steps"]  # every step up to the stop
    events = recorded.events("/runs/adaptive")
    assert events[-2] == f"{status}: {reason}" and events[-1].startswith(f"run_end: {status}")


def test_a_second_ctrl_c_does_not_write_the_interruption_twice(tmp_path: Path) -> None:
    process, rrd, summary_path = start_long_run(tmp_path)
    process.send_signal(signal.SIGINT)
    process.send_signal(signal.SIGINT)
    _out, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err
    assert_closed(rrd)
    summary = json.loads(summary_path.read_text())
    assert summary["status"] == "interrupted"
    assert [e["kind"] for e in summary["events"]].count("interrupted") == 1
    assert Recorded(rrd).events("/runs/adaptive").count("interrupted: stopped by the user (Ctrl-C)") == 1


@pytest.mark.parametrize("moment", ["arguments", "scenario", "warm_up"])
def test_ctrl_c_during_start_up_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                            monkeypatch: pytest.MonkeyPatch, moment: str) -> None:
    """Ctrl-C at fixed moments of the start-up, from the earliest the project's own code controls (its stop
    handlers installed, the arguments about to be read) to the kernels' warm-up: one line, exit 130, nothing
    written. (Deterministic: the signal is raised by the code at that moment, not sent after a guessed delay.)"""
    import signal as signals

    from hexarotor.cli import main as cli

    def interrupting(function):
        def wrapped(*args, **kwargs):
            signals.raise_signal(signals.SIGINT)
            return function(*args, **kwargs)
        return wrapped

    target = {"arguments": "_parser", "scenario": "_prepare", "warm_up": "_warm_up"}[moment]
    monkeypatch.setattr(cli, target, interrupting(getattr(cli, target)))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "circle_fault", "--summary", str(tmp_path / "s.json")]) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines() == ["hexarotor: stopped by the user (Ctrl-C)"], err
    assert not (tmp_path / "s.json").exists() and not (tmp_path / "runs").exists()


def test_ctrl_c_after_the_flight_began_keeps_the_summary(tmp_path: Path) -> None:
    """A real SIGINT, sent once the command says (its readiness marker on standard output) that it is flying."""
    process = subprocess.Popen([sys.executable, "-m", "hexarotor", "run", "circle_fault", "--duration", "3600",
                                "--no-record", "--summary", str(tmp_path / "s.json")], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    for line in process.stdout:
        lines.append(line)
        if ": flying " in line:
            break
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "Traceback" not in err, err
    assert json.loads((tmp_path / "s.json").read_text())["status"] == "interrupted", "".join(lines) + out


def test_a_second_stop_right_after_the_first_is_written_adds_no_event() -> None:
    """The exact order a quick double Ctrl-C can take: the first stop is seen and written as an event, and the
    second arrives (as KeyboardInterrupt) while that event is being delivered."""
    from conftest import KeepLog

    from hexarotor.engine.stopping import STOP
    from hexarotor.scenario.build import build_simulation
    from hexarotor.scenario.parse import load_scenario

    class SecondCtrlC(KeepLog):
        def event(self, event) -> None:
            super().event(event)
            if event.kind == "interrupted" and [e.kind for e in self.events].count("interrupted") == 1:
                raise KeyboardInterrupt  # the second one, while the first is being written

    def first_ctrl_c(fraction: float) -> None:  # progress is reported every 50 of the 1000 steps
        STOP.signum = signal.SIGINT

    sink = SecondCtrlC()
    result = build_simulation(load_scenario("hover").with_duration(1.0)).run([sink], progress=first_ctrl_c)
    assert result.status == "interrupted" and result.steps == 50
    for kinds in ([e.kind for e in sink.events], [e.kind for e in result.events]):
        assert kinds.count("interrupted") == 1 and kinds[-2:] == ["interrupted", "run_end"]
