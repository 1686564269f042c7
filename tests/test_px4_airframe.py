"""`hexarotor airframe from-px4`: a rotor table from PX4's parameters. The allocation matrix the testbed builds
from it (MuJoCo's model) must equal PX4's own effectiveness of the control allocation's parameters, computed here
in FRD with PX4's formula (ActuatorEffectivenessRotors: force CT·a, moment CT·(p × a) − CT·KM·a) and turned to
FLU; and for a v1.12 log the mixer table PX4 flew (checked against PX4's logs in test_px4_replay.py) must
decouple the converted airframe's axes."""

import os
from pathlib import Path

import numpy as np
import pytest

from hexarotor.cli import main as cli
from hexarotor.controllers.px4.geometries import mixer_rows
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.airframe import load_airframe
from hexarotor.vehicle.model import VehicleOverrides, build_model

DATA = Path(os.environ.get("HEXAROTOR_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
LOG = DATA / "rflymad" / "hil_motor1_efficiency_0.0.ulg"
#: A hexarotor with its rotors off the plane and one thrust axis tilted, in PX4's CA_ parameters (FRD).
ROTORS = [  # PX, PY, PZ, AX, AY, AZ, KM, CT
    (0.30, 0.00, -0.02, 0.0, 0.0, -1.0, 0.05, 7.0), (-0.15, 0.26, 0.0, 0.0, 0.0, -1.0, -0.05, 7.0),
    (-0.15, -0.26, 0.01, 0.0, 0.0, -1.0, 0.05, 7.0), (0.15, -0.26, 0.0, 0.1, 0.0, -0.995, -0.04, 7.0),
    (0.15, 0.26, 0.0, 0.0, 0.0, -1.0, 0.05, 7.0), (-0.30, 0.0, 0.0, 0.0, 0.0, -1.0, -0.05, 7.0),
]


def params_file(path: Path) -> Path:
    lines = ["# Onboard parameters for Vehicle 1", f"1\t1\tCA_ROTOR_COUNT\t{len(ROTORS)}\t6"]
    for i, values in enumerate(ROTORS):
        for key, value in zip(("PX", "PY", "PZ", "AX", "AY", "AZ", "KM", "CT"), values, strict=True):
            lines.append(f"1\t1\tCA_ROTOR{i}_{key}\t{value}\t9")
    path.write_text("\n".join(lines) + "\n")
    return path


def allocation_matrix(airframe_path: Path) -> np.ndarray:
    return read_vehicle(build_model(VehicleOverrides(), load_airframe(str(airframe_path)))).allocation_matrix


def test_the_converted_table_has_px4_s_effectiveness(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "hexa.toml"
    assert cli.main(["airframe", "from-px4", str(params_file(tmp_path / "hexa.params")), "--mass", "2.5",
                     "--inertia", "0.05", "0.05", "0.09", "--out", str(out)]) == 0
    capsys.readouterr()
    flu = np.diag([1.0, -1.0, -1.0])
    expected = np.zeros((6, len(ROTORS)))
    for i, (px, py, pz, ax, ay, az, km, ct) in enumerate(ROTORS):
        a = np.array([ax, ay, az]) / np.linalg.norm([ax, ay, az])
        p = np.array([px, py, pz])
        force, moment = ct * a, ct * np.cross(p, a) - ct * km * a  # PX4, FRD, per unit of u²
        expected[:3, i], expected[3:, i] = flu @ force / ct, flu @ moment / ct  # FLU, per newton
    np.testing.assert_allclose(allocation_matrix(out), expected, atol=1e-9)
    assert load_airframe(str(out)).rotors[0].thrust_max == 7.0
    text = out.read_text()
    assert "mass 2.5 kg" in text and "time constant 0.02 s (the testbed's default" in text


@pytest.mark.skipif(not LOG.exists(), reason=f"the RflyMAD PX4 logs are not in {DATA / 'rflymad'}")
def test_a_v1_12_log_gives_the_mixer_s_geometry(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "rfly.toml"
    arguments = ["airframe", "from-px4", str(LOG), "--mass", "1.5", "--inertia", "0.03", "0.03", "0.05"]
    assert cli.main(arguments) == 2
    error = capsys.readouterr().err
    assert "give --arm-length and --thrust-max" in error and error.count("\n") == 1
    assert cli.main([*arguments, "--arm-length", "0.225", "--thrust-max", "9", "--out", str(out)]) == 0
    capsys.readouterr()
    b = allocation_matrix(out)
    # the testbed's B in PX4's frame, rows roll, pitch, yaw torque and thrust: the mixer's table must decouple it
    frd = np.vstack([b[3], -b[4], -b[5], b[2]])
    mixed = frd @ mixer_rows("quad_x").reshape(-1, 4)
    assert np.all(np.diag(mixed) > 0.0)
    np.testing.assert_allclose(mixed - np.diag(np.diag(mixed)), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(*load_airframe(str(out)).rotors[0].position[:2]), 0.225, rtol=1e-6)
    assert cli.main([*arguments, "--arm-length", "0.225", "--thrust-max", "9", "--out", str(out)]) == 2  # exists


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    params = params_file(tmp_path / "hexa.params")
    for extra, message in ((["--mass", "0", "--inertia", "1", "1", "1"], "--mass: must be a positive"),
                           (["--mass", "1", "--inertia", "1", "-1", "1"], "--inertia: must be three positive"),
                           (["--mass", "1", "--inertia", "1", "1", "1", "--out", str(tmp_path / "a.txt")],
                            "must end in .toml")):
        assert cli.main(["airframe", "from-px4", str(params), *extra]) == 2
        error = capsys.readouterr().err
        assert message in error and error.count("\n") == 1, error
    params.write_text("1\t1\tCA_ROTOR_COUNT\t2\t6\n1\t1\tCA_ROTOR0_PX\t0.1\t9\n")
    assert cli.main(["airframe", "from-px4", str(params), "--mass", "1", "--inertia", "1", "1", "1"]) == 2
    assert "CA_ROTOR0_PY: missing" in capsys.readouterr().err


def test_px4_s_mixer_generator_gives_px4_s_table() -> None:
    """px_generate_mixers.py's normalisation, redone here, gives the quad_x table PX4's MultirotorMixer.cpp holds
    (the one the replay checks against PX4's logs); its hex_x table decouples the hex_x geometry."""
    from hexarotor.controllers.px4.geometries import GEOMETRIES, POSITIONS

    s = 0.707107
    assert GEOMETRIES["quad_x"] == ((-s, s, 1.0, 1.0), (s, -s, 1.0, 1.0), (s, s, -1.0, 1.0), (-s, -s, -1.0, 1.0))
    rotors = POSITIONS["hex_x"]["rotors"]
    positions, spins = np.array([r[0] for r in rotors]), np.array([1.0 if r[2] == "ccw" else -1.0 for r in rotors])
    frd = np.vstack([-positions[:, 1], positions[:, 0], 0.05 * spins, np.ones(6)])  # roll, pitch, yaw, thrust
    mixed = frd @ np.array(GEOMETRIES["hex_x"])
    np.testing.assert_allclose(mixed - np.diag(np.diag(mixed)), 0.0, atol=1e-5)
    assert np.all(np.diag(mixed) > 0.0)


def test_a_v1_12_hexacopter_log(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    params = tmp_path / "hexa.params"
    params.write_text("1\t1\tSYS_AUTOSTART\t6001\t6\n")
    out = tmp_path / "hexa.toml"
    assert cli.main(["airframe", "from-px4", str(params), "--mass", "2", "--inertia", "0.05", "0.05", "0.09",
                     "--arm-length", "0.3", "--thrust-max", "10", "--out", str(out)]) == 0
    capsys.readouterr()
    airframe = load_airframe(str(out))
    assert len(airframe.rotors) == 6 and airframe.rotors[0].position == pytest.approx((0.0, -0.3, 0.0))
    assert airframe.rotors[0].spin == "cw"


def test_more_bad_input_found_by_a_review(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A name that would inject TOML, a fractional or negative rotor count, a zero thrust, a parameter given twice,
    a folder for a file: each one line, exit 2, nothing written."""
    params = params_file(tmp_path / "hexa.params")
    common = ["airframe", "from-px4", str(params), "--mass", "1", "--inertia", "1", "1", "1"]
    out = tmp_path / "x.toml"
    assert cli.main([*common, "--name", 'evil" # ', "--out", str(out)]) == 2
    assert "--name:" in capsys.readouterr().err and not out.exists()
    for count, message in (("2.5", "must be a whole number"), ("-1", "must be a whole number"),
                           ("0", "must be a whole number")):
        text = params_file(tmp_path / "c.params").read_text().replace(f"CA_ROTOR_COUNT\t{len(ROTORS)}",
                                                                      f"CA_ROTOR_COUNT\t{count}")
        (tmp_path / "c.params").write_text(text)
        assert cli.main(["airframe", "from-px4", str(tmp_path / "c.params"), "--mass", "1", "--inertia", "1", "1",
                         "1"]) == 2
        error = capsys.readouterr().err
        assert f"CA_ROTOR_COUNT: {message}" in error and error.count("\n") == 1, error
    text = params_file(tmp_path / "z.params").read_text().replace("CA_ROTOR0_CT\t7.0", "CA_ROTOR0_CT\t0.0")
    (tmp_path / "z.params").write_text(text)
    assert cli.main(["airframe", "from-px4", str(tmp_path / "z.params"), "--mass", "1", "--inertia", "1", "1",
                     "1"]) == 2
    assert "CA_ROTOR0_CT: must be positive" in capsys.readouterr().err
    twice = tmp_path / "twice.params"
    twice.write_text("1\t1\tCA_ROTOR_COUNT\t1\t6\n1\t1\tCA_ROTOR_COUNT\t2\t6\n")
    assert cli.main(["airframe", "from-px4", str(twice), "--mass", "1", "--inertia", "1", "1", "1"]) == 2
    assert "twice.params:2: CA_ROTOR_COUNT: given twice (first on line 1)" in capsys.readouterr().err
    assert cli.main(["airframe", "from-px4", str(tmp_path), "--mass", "1", "--inertia", "1", "1", "1"]) == 2
    assert "is a folder" in capsys.readouterr().err
