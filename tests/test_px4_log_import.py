"""`hexarotor log import`: a PX4 ULog in the testbed's time-series schema. The frames are checked against physics
the log holds elsewhere: the imported accelerometer (FLU) equals Rᵀ(a + g e_z) with R from the imported
attitude and a the estimator's own acceleration (vehicle_local_position, NED, turned here independently), through
a flight with a motor failure; and the imported log plots beside a simulated one."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from hexarotor.cli import main as cli
from hexarotor.io.timeseries import column_plan

DATA = Path(os.environ.get("HEXAROTOR_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
LOG = DATA / "rflymad" / "hil_motor1_efficiency_0.4.ulg"
pytestmark = pytest.mark.skipif(not LOG.exists(), reason=f"the RflyMAD PX4 logs are not in {DATA / 'rflymad'} "
                                                          "(set HEXAROTOR_DATA to the folder holding rflymad/)")


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), written out (body → world)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> tuple[Path, dict, dict]:
    out = tmp_path_factory.mktemp("import") / "px4.parquet"
    assert cli.main(["log", "import", str(LOG), "--out", str(out)]) == 0
    import pyarrow.parquet as pq

    table = pq.read_table(out)
    return out, table.to_pydict(), json.loads(table.schema.metadata[b"hexarotor"])


def test_the_imported_accelerometer_is_the_imported_attitude_s_specific_force(imported) -> None:
    from pyulog import ULog

    _, columns, metadata = imported
    log = {d.name: d.data for d in ULog(str(LOG)).data_list}
    local = log["vehicle_local_position"]
    time = np.asarray(columns["time"])
    rows = np.searchsorted(time, (local["timestamp"] - metadata["log_start_us"]) * 1e-6, side="right") - 1
    kept = rows >= 0
    rows = rows[kept]
    acceleration = np.column_stack([local["ax"][kept], -local["ay"][kept], -local["az"][kept]])  # NED → x, y, up
    gravity = np.array([0.0, 0.0, 9.80665])
    expected = np.array([rotation(*angles).T @ (a + gravity) for angles, a in
                         zip(np.column_stack([np.asarray(columns[k])[rows] for k in ("roll", "pitch", "yaw")]),
                             acceleration, strict=True)])
    measured = np.column_stack([np.asarray(columns[f"imu_accel_{a}"])[rows] for a in "xyz"])
    assert np.std(expected, axis=0).min() > 2.0  # the motor failure shakes every axis: the check can fail
    assert np.all(np.median(np.abs(measured - expected), axis=0) < 0.1)
    for i in range(3):
        assert np.corrcoef(measured[:, i], expected[:, i])[0, 1] > 0.99


def test_the_import_has_the_testbed_s_columns_and_px4_s_own(imported) -> None:
    _, columns, metadata = imported
    for name, *_ in column_plan(4):
        assert name in columns, name
    for name in ("control_roll", "control_thrust", "pwm_1", "pwm_4", "rate_setpoint_z", "imu_gyro_x"):
        assert name in columns, name
    assert columns["time"][0] == 0.0 and np.all(np.diff(columns["time"]) > 0)
    assert np.isnan(columns["thrust_command_1"]).all()  # a log has no thrust in newtons
    assert metadata["parameters"]["MC_ROLLRATE_P"] == pytest.approx(0.08)
    assert metadata["info"]["ver_hw"] == "PX4_FMU_V5"
    assert any("Armed" in message for _, _, message in metadata["messages"])
    # a hover before the fault: z up, the accelerometer reading +g on the body's z (FLU)
    hover = (np.asarray(columns["time"]) > 8.0) & (np.asarray(columns["time"]) < 12.0)
    assert np.asarray(columns["z"])[hover].min() > 1.0
    assert np.median(np.asarray(columns["imu_accel_z"])[hover]) == pytest.approx(9.81, abs=0.3)


def test_an_imported_log_plots_overlaid_on_a_simulated_flight(imported, tmp_path: Path,
                                                              capsys: pytest.CaptureFixture) -> None:
    out, _, _ = imported
    simulated = tmp_path / "sim.parquet"
    assert cli.main(["run", "x500_hover", "--duration", "0.5", "--log", str(simulated), "--no-record",
                     "--summary", str(tmp_path / "sim.json")]) == 0
    figures = tmp_path / "figures"
    assert cli.main(["plot", str(out), str(simulated), "--overlay", "--out", str(figures)]) == 0
    assert sorted(p.name for p in figures.iterdir()) == sorted(
        ["position.png", "position_error.png", "attitude.png", "thrust.png", "effectiveness.png"])
    capsys.readouterr()
    assert cli.main(["log", "import", str(LOG), "--out", str(out)]) == 2  # exists: kept without --force
    assert "already exists" in capsys.readouterr().err
    assert cli.main(["log", "import", str(LOG), "--out", str(tmp_path / "x.csv")]) == 2
    assert cli.main(["log", "import", str(LOG), "--out", str(tmp_path / "y.parquet"), "--rotors", "0"]) == 2
