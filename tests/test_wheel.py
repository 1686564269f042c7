"""The built wheel, installed into a fresh virtual environment, works from any directory (not only an editable
install run from the repository): it carries the models and scenarios and installs no generic top-level name."""

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = [
    pytest.mark.skipif(os.environ.get("HEXAROTOR_SKIP_WHEEL_TEST") == "1",
                       reason="HEXAROTOR_SKIP_WHEEL_TEST=1 (mutation runs)"),
    # One worker builds and installs the wheel once for both tests; as the largest group it is handed out first.
    pytest.mark.xdist_group("wheel"),
    pytest.mark.slow,  # building and installing the wheel: ≈50 s
]


def _source_tree(destination: Path) -> Path:
    """A copy of the committed-or-working files (no venv, caches, runs), so the build writes nothing here."""
    ignore = shutil.ignore_patterns(".git", ".venv", "build", "dist", "runs", "*.egg-info", "__pycache__",
                                    ".pytest_cache", ".ruff_cache", "*.rrd")
    return Path(shutil.copytree(ROOT, destination / "source", ignore=ignore))


def run(*command: str | Path, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    done = subprocess.run([str(c) for c in command], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{command}: {done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(venv, wheel): the wheel built from a copy of the tree, installed with its dependencies in a new venv."""
    work = tmp_path_factory.mktemp("wheel")
    source = _source_tree(work)
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", work / "dist",
        source, cwd=work)
    (wheel,) = (work / "dist").glob("hexarotor-*.whl")
    venv = work / "venv"
    run(sys.executable, "-m", "venv", venv, cwd=work)
    run(venv / "bin" / "python", "-m", "pip", "install", "-q", wheel, cwd=work)
    return venv, wheel


def test_wheel_ships_models_and_scenarios_under_the_package_name(installed: tuple[Path, Path]) -> None:
    _, wheel = installed
    names = zipfile.ZipFile(wheel).namelist()
    top_level = {name.split("/")[0] for name in names}
    assert top_level == {"hexarotor", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}
    for needed in ("hexarotor/models/scene.xml", "hexarotor/models/hexarotor.xml", "hexarotor/models/README.md",
                   "hexarotor/scenarios/circle_fault.toml", "hexarotor/scenarios/README.md",
                   "hexarotor/scenarios/campaigns/single_rotor_hover.toml", "hexarotor/scenarios/campaigns/README.md",
                   "hexarotor/controllers/backstepping.py", "hexarotor/controllers/allocation/adaptive.py",
                   "hexarotor/models/airframes/thesis_hexarotor.toml",
                   "hexarotor/models/airframes/tilted_octorotor.toml",
                   "hexarotor/engine/codegen.py", "hexarotor/vehicle/builder.py"):
        assert needed in names


def test_installed_commands_work_outside_the_repository(installed: tuple[Path, Path], tmp_path: Path) -> None:
    venv, _ = installed
    command = venv / "bin" / "hexarotor"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    listing = run(command, "list", cwd=elsewhere).stdout
    scenarios, campaigns, airframes = listing.split("\n\n")
    shipped = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    assert [line.split()[0] for line in scenarios.splitlines()[1:]] == shipped
    assert [line.split()[0] for line in campaigns.splitlines()[1:]] == sorted(
        p.stem for p in (ROOT / "scenarios" / "campaigns").glob("*.toml"))
    assert "(invalid" not in listing
    assert [line.split()[0] for line in airframes.splitlines()[1:]] == sorted(
        p.stem for p in (ROOT / "models" / "airframes").glob("*.toml"))
    report = json.loads(run(command, "model", "--json", cwd=elsewhere).stdout)
    assert report["hover_thrust_n"] == pytest.approx([4.7947] * 6, abs=1e-4)
    run(command, "run", "hover", "--duration", "0.2", "--summary", "hover.json", cwd=elsewhere)
    summary = json.loads((elsewhere / "hover.json").read_text())
    assert summary["status"] == "completed" and summary["steps"] == 200
    assert summary["scenario_file"].endswith("hexarotor/scenarios/hover.toml")
    assert (elsewhere / "hover.rrd").stat().st_size > 0
    # A scenario file of the user's own, by path.
    (elsewhere / "mine.toml").write_text('duration = 0.1\n[reference]\ntype = "hover"\n[vehicle]\ntilt_deg = 40\n')
    run(command, "run", "mine.toml", "--no-record", "--summary", "mine.json", cwd=elsewhere)
    assert json.loads((elsewhere / "mine.json").read_text())["steps"] == 100
    # A shipped redundant airframe, by name, and the MJCF of one.
    run(command, "run", "octorotor_rotor_loss", "--duration", "0.1", "--no-record", "--summary", "octo.json",
        cwd=elsewhere)
    assert json.loads((elsewhere / "octo.json").read_text())["metrics"]["effectiveness_true"] == [1.0] * 8
    run(command, "model", "--vehicle", "tilted_octorotor", "--mjcf", "octo.xml", cwd=elsewhere)
    assert "thrust_8" in (elsewhere / "octo.xml").read_text()
    # A shipped campaign, by name, in worker processes of the installed package (two runs, shortened).
    (elsewhere / "small.toml").write_text(
        'base = "hover"\nallocations = ["nominal", "adaptive"]\nruns = 2\nduration = 0.5\n[faults]\nstart = 0.2\n')
    run(command, "campaign", "small.toml", "--workers", "2", "--out", "small", cwd=elsewhere)
    assert json.loads((elsewhere / "small" / "statistics.json").read_text())["flights"] == 4
    printed = run(command, "campaign", "single_rotor_hover", "--scenario", "7", cwd=elsewhere).stdout
    assert 'name = "single_rotor_hover-000007"' in printed
    # No generic top-level package: `controllers` is only importable as hexarotor.controllers.
    probe = ("import importlib.util, hexarotor.controllers; "
             "print(importlib.util.find_spec('controllers'), importlib.util.find_spec('models'))")
    assert run(venv / "bin" / "python", "-c", probe, cwd=elsewhere).stdout.split() == ["None", "None"]
