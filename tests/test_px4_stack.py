"""`[controller] type = "px4"`: PX4 v1.12.3's stack flying in the engine — the frames (a reference north, left or
turned gives the moment that goes there), the wrench it asks for equal to what PX4's mixer then delivers, a set
point reached on the x500, its parameters from a file with their provenance in the summary, and its bad input."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import KeepLog

from hexarotor.cli import main as cli
from hexarotor.controllers.kernel import section
from hexarotor.controllers.px4.plugin_objects import Px4Controller
from hexarotor.controllers.px4.stack import MAP, px4_mixer_kernel
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import parse_scenario

DATA = Path(os.environ.get("HEXAROTOR_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
HOVER = """
duration = {duration}
[vehicle]
airframe = "{airframe}"
[reference]
type = "hover"
position = [1.0, 0.0, 1.5]
[controller]
type = "px4"
{controller}
[allocation]
type = "{allocation}"
"""


def built(allocation: str = "px4_mixer", duration: float = 0.01, airframe: str = "x500", controller: str = ""):
    return build_simulation(parse_scenario(HOVER.format(duration=duration, allocation=allocation,
                                                        airframe=airframe, controller=controller), "px4.toml"))


def first_step(reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """W_des and ξ of the stack's first step from rest, level at the origin, towards `reference` (33)."""
    controller: Px4Controller = built().controller
    state = np.zeros(16)
    wrench, xi, errors = np.zeros(6), np.zeros(6), np.zeros(9)
    controller.compute(state, np.eye(3), reference, wrench, xi, errors)
    return wrench, xi


def test_the_frames_the_moments_point_where_the_reference_is() -> None:
    reference = np.zeros(33)
    reference[2] = 0.0
    hold, _ = first_step(reference)
    assert hold[2] > 0.0 and np.abs(hold[3:]).max() < 1e-12  # thrust up, no moment
    north = reference.copy()
    north[0] = 1.0
    wrench, _ = first_step(north)
    assert wrench[4] > 1e-3 and abs(wrench[3]) < 1e-9  # FLU: +My tips the nose down, towards +x
    left = reference.copy()
    left[1] = 1.0
    wrench, _ = first_step(left)
    assert wrench[3] < -1e-3 and abs(wrench[4]) < 1e-9  # −Mx lowers the left side, towards +y
    turned = reference.copy()
    turned[11] = 0.5  # yaw +0.5 rad, counter-clockwise seen from above
    wrench, _ = first_step(turned)
    assert wrench[5] > 1e-3


def test_the_wrench_asked_is_what_px4_s_mixer_delivers(tmp_path: Path) -> None:
    """W_des = B diag(T_max) M c; the px4_mixer allocation's thrusts of the same controls c, through the thrust
    model THR_MDL_FAC = 0.3 and its inverse, give B λ = W_des wherever nothing saturates."""
    parameters = tmp_path / "vehicle.params"
    parameters.write_text("1\t1\tTHR_MDL_FAC\t0.3\t9\n")
    simulation = built(controller=f'parameters = "{parameters}"')
    assert simulation.allocator.kernel().parameters[20] == pytest.approx(0.3)  # (rows 16, T_max 4, then f)
    controller, allocator = simulation.controller, simulation.allocator
    vehicle = simulation.vehicle
    rng = np.random.default_rng(3)
    spec = allocator.kernel()
    wrench_map = section(controller.kernel().parameters, MAP).reshape(6, 4)  # what the kernel's W_des is made of
    checked = 0
    for _ in range(200):
        controls = np.array([*rng.uniform(-0.05, 0.05, 3), rng.uniform(0.3, 0.7)])
        wrench = wrench_map @ controls
        thrust, estimate = np.zeros(4), np.zeros(4)
        px4_mixer_kernel(wrench, np.array([*controls, 0.0, 0.0]), 0.001, spec.parameters.copy(), np.empty(0),
                         np.ones(4), np.zeros(16), thrust, estimate)
        if np.all((thrust > 1e-6) & (thrust < vehicle.thrust_max - 1e-6)):
            np.testing.assert_allclose(vehicle.allocation_matrix @ thrust, wrench, atol=1e-9)
            checked += 1
    assert checked > 150


@pytest.mark.parametrize("allocation", ["px4_mixer", "prioritized"])
def test_the_x500_reaches_its_set_point_on_px4_s_stack(allocation: str) -> None:
    simulation = built(allocation, duration=12.0)
    keep = KeepLog()
    assert simulation.run([keep]).status == "completed"
    log = keep.log
    np.testing.assert_allclose(log.position[-1], [1.0, 0.0, 1.5], atol=0.03)
    assert np.abs(log.position[:, 1]).max() < 0.01  # no sideways excursion
    assert np.abs(log.position[200:, 0]).max() < 1.25  # PX4's gains: a small overshoot, no oscillation
    tilt = np.degrees(np.abs(log.attitude[:, 1])).max()
    assert 1.0 < tilt < 45.0  # it tilts to go, within MPC_TILTMAX_AIR


@pytest.mark.skipif(not (DATA / "rflymad").is_dir(), reason=f"the RflyMAD PX4 logs are not in {DATA / 'rflymad'}")
def test_parameters_from_a_log_and_their_provenance(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    log = DATA / "rflymad" / "hil_motor1_efficiency_0.0.ulg"
    scenario = tmp_path / "px4.toml"
    scenario.write_text(HOVER.format(duration=0.5, allocation="px4_mixer", airframe="x500",
                                     controller=f'parameters = "{log}"'))
    summary = tmp_path / "s.json"
    assert cli.main(["run", str(scenario), "--no-record", "--summary", str(summary)]) == 0
    capsys.readouterr()
    settings = json.loads(summary.read_text())["controller_settings"]
    assert settings["mixer_geometry"] == "quad_x"
    used = settings["px4_parameters"]
    assert used["MC_ROLLRATE_P"] == {"value": pytest.approx(0.08), "from": str(log)}
    assert used["MPC_XY_P"]["from"] == str(log)
    assert set(used) >= {"MC_YAW_WEIGHT", "MPC_THR_HOVER", "IMU_DGYRO_CUTOFF", "THR_MDL_FAC"}


def test_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    cases = (
        (HOVER.format(duration=0.1, allocation="px4_mixer", airframe="thesis_hexarotor", controller=""),
         "controller.type: needs a vehicle PX4's v1.12.3 mixers fly"),
        (HOVER.format(duration=0.1, allocation="px4_mixer", airframe="x500",
                      controller='parameters = "absent.params"'), "absent.params: no such file"),
        (HOVER.format(duration=0.1, allocation="px4_mixer", airframe="x500", controller="position_rate = 2000.0"),
         "controller.position_rate: 2000 Hz is above the control rate"),
        (HOVER.format(duration=0.1, allocation="px4_mixer", airframe="x500", controller="").replace(
            'type = "px4"', 'type = "geometric_cascade"'), "px4_mixer mixes the px4 controller's normalised"),
    )
    for text, message in cases:
        path = tmp_path / "bad.toml"
        path.write_text(text)
        assert cli.main(["run", str(path), "--no-record", "--summary", str(tmp_path / "s.json"), "--force"]) == 2
        error = capsys.readouterr().err
        assert message in error and error.count("\n") == 1, error


def test_model_lists_what_the_stack_reads(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    params = tmp_path / "vehicle.params"
    params.write_text("1\t1\tMPC_XY_P\t1.2\t9\n")
    assert cli.main(["model", "--vehicle", "x500", "--px4", str(params), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["px4"]
    assert report["mixer_geometry"] == "quad_x"
    assert report["parameters"]["MPC_XY_P"] == {"value": 1.2, "from": str(params)}
    assert report["parameters"]["MPC_Z_P"]["from"].startswith("PX4 v1.12.3 default (src/modules/mc_pos_control")
    assert cli.main(["model", "--vehicle", "thesis_hexarotor", "--px4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["px4"]["mixer_geometry"] is None


def test_loop_rates_are_bounded(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for controller, message in (("position_rate = 0.001", "controller.position_rate:"),
                                ("position_rate = 200.0\nattitude_rate = 100.0",
                                 "controller.position_rate: 200 Hz is above attitude_rate")):
        path = tmp_path / "rates.toml"
        path.write_text(HOVER.format(duration=0.1, allocation="px4_mixer", airframe="x500", controller=controller))
        assert cli.main(["run", str(path), "--no-record", "--summary", str(tmp_path / "s.json"), "--force"]) == 2
        error = capsys.readouterr().err
        assert message in error and error.count("\n") == 1, error


def test_a_relative_parameter_file_is_beside_the_scenario(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "vehicle"
    folder.mkdir()
    (folder / "mine.params").write_text("1\t1\tMPC_XY_P\t1.1\t9\n")
    (folder / "px4.toml").write_text(HOVER.format(duration=0.05, allocation="px4_mixer", airframe="x500",
                                                  controller='parameters = "mine.params"'))
    monkeypatch.chdir(tmp_path)  # elsewhere than the scenario
    summary = tmp_path / "s.json"
    assert cli.main(["run", str(folder / "px4.toml"), "--no-record", "--summary", str(summary)]) == 0
    capsys.readouterr()
    used = json.loads(summary.read_text())["controller_settings"]["px4_parameters"]["MPC_XY_P"]
    assert used == {"value": 1.1, "from": str(folder / "mine.params")}
