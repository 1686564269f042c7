"""PX4's loops (hexarotor.controllers.px4) against known answers, and replayed on PX4's own flight logs: the
RflyMAD hardware-in-the-loop logs (PX4 v1.12.3, a quadrotor X, full-rate control topics), where each loop's
output must equal PX4's logged output within 2 % of its spread (the mixer's to the microsecond), with at most 5 %
of samples left out. The logs live outside the repository (HEXAROTOR_DATA, default ../shared/data); tests that
need them skip, saying so, where they are absent."""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from hexarotor.cli import main as cli
from hexarotor.controllers.px4.attitude_control import attitude_control_update, attitude_gains
from hexarotor.controllers.px4.geometries import mixer_rows
from hexarotor.controllers.px4.mixer import SAT_ROLL_NEG, SAT_ROLL_POS, SATURATION_SIZE, mix, pwm_outputs
from hexarotor.controllers.px4.rate_control import rate_control_update, rate_gains
from hexarotor.errors import UsageError
from hexarotor.px4.parameters import DEFAULTS, RELEASE, Px4Parameters, read_parameters
from hexarotor.px4.replay import replay

DATA = Path(os.environ.get("HEXAROTOR_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
HIL = sorted((DATA / "rflymad").glob("hil_motor1_efficiency_*.ulg"))
needs_logs = pytest.mark.skipif(not HIL, reason=f"the RflyMAD PX4 logs are not in {DATA / 'rflymad'} "
                                                "(set HEXAROTOR_DATA to the folder holding rflymad/)")


def defaults() -> dict[str, float]:
    return {name: value for name, (value, _) in DEFAULTS.items()}


# -- the loops against known answers -------------------------------------------------------------------------

def test_the_rate_loop_is_pid_with_feed_forward_then_its_integrator_steps() -> None:
    p = defaults() | {"MC_ROLLRATE_K": 2.0, "MC_PITCHRATE_FF": 0.1}
    gains = rate_gains(p)
    rate, setpoint, alpha = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.4, -0.1]), np.array([2.0, -1.0, 0.5])
    integral, torque = np.array([0.01, -0.02, 0.03]), np.zeros(3)
    rate_control_update(rate, setpoint, alpha, 0.004, False, gains, np.zeros(6), integral, torque)
    error = setpoint - rate
    k = np.array([2.0, 1.0, 1.0])
    proportional, integral_gain = k * np.array([0.15, 0.15, 0.2]), k * np.array([0.2, 0.2, 0.1])
    derivative, feed_forward = k * np.array([0.003, 0.003, 0.0]), np.array([0.0, 0.1, 0.0])
    np.testing.assert_allclose(torque, proportional * error + [0.01, -0.02, 0.03] - derivative * alpha
                               + feed_forward * setpoint, rtol=1e-15)
    factor = 1.0 - (error / math.radians(400.0)) ** 2
    np.testing.assert_allclose(integral, [0.01, -0.02, 0.03] + factor * integral_gain * error * 0.004, rtol=1e-15)


def test_the_rate_integrator_stops_on_a_saturated_axis_clamps_and_waits_while_landed() -> None:
    gains = rate_gains(defaults())
    rate, setpoint = np.zeros(3), np.array([1.0, -1.0, 1.0])
    integral, torque = np.zeros(3), np.zeros(3)
    saturation = np.zeros(6)
    saturation[0] = 1.0  # roll saturated positive: a positive error does not integrate
    saturation[4] = 1.0  # pitch saturated negative: a negative error does not integrate
    rate_control_update(rate, setpoint, np.zeros(3), 0.004, False, gains, saturation, integral, torque)
    assert integral[0] == 0.0 and integral[1] == 0.0 and integral[2] > 0.0
    integral[:] = 0.29
    for _ in range(10):
        rate_control_update(rate, np.full(3, 3.0), np.zeros(3), 0.02, False, gains, np.zeros(6), integral, torque)
    np.testing.assert_allclose(integral, 0.3)  # MC_*_INT_LIM
    before = integral.copy()
    rate_control_update(rate, -setpoint, np.zeros(3), 0.004, True, gains, np.zeros(6), integral, torque)
    np.testing.assert_array_equal(integral, before)


def quaternion(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * axis)])


def test_the_attitude_loop_weights_yaw_and_limits_the_rates() -> None:
    p = defaults()
    gains = attitude_gains(p)
    rates = np.zeros(3)
    # a pure yaw error of 0.2 rad: the rate is K_yaw/w · 2 sin(w·0.1) about z (the weight scales the angle)
    attitude_control_update(quaternion([0, 0, 1], 0.3), quaternion([0, 0, 1], 0.5), math.nan, gains, rates)
    w = 0.4
    np.testing.assert_allclose(rates, [0.0, 0.0, 2.8 / w * 2 * math.sin(w * 0.1)], atol=1e-12)
    # a pure roll error: the tilt is not weighted
    attitude_control_update(quaternion([1, 0, 0], 0.0), quaternion([1, 0, 0], 0.1), math.nan, gains, rates)
    np.testing.assert_allclose(rates, [6.5 * 2 * math.sin(0.05), 0.0, 0.0], atol=1e-12)
    # a large roll error: clipped at MC_ROLLRATE_MAX
    attitude_control_update(quaternion([1, 0, 0], 0.0), quaternion([1, 0, 0], 1.5), math.nan, gains, rates)
    assert rates[0] == pytest.approx(math.radians(220.0))
    # the yaw rate feed-forward about the world's z axis, level: all of it on the body's z
    attitude_control_update(quaternion([0, 0, 1], 0.2), quaternion([0, 0, 1], 0.2), 0.5, gains, rates)
    np.testing.assert_allclose(rates, [0.0, 0.0, 0.5], atol=1e-12)


def test_the_mixer_mixes_inverts_the_thrust_model_and_gives_up_roll_before_thrust() -> None:
    rotors = mixer_rows("quad_x")
    outputs, flags, scratch, pwm = np.zeros(4), np.zeros(SATURATION_SIZE), np.zeros(4), np.zeros(4)
    # hover, no attitude demand, THR_MDL_FAC f: the u whose thrust (1 − f) u + f u² is the command
    f = 0.3
    mix(np.array([0.0, 0.0, 0.0, 0.5]), rotors, 0, f, outputs, flags, scratch)
    u = (outputs + 1.0) / 2.0
    np.testing.assert_allclose((1 - f) * u + f * u * u, 0.5, rtol=1e-12)
    # a roll demand: the right rotors (1, 4) slow, the left ones (2, 3) speed up, by the table's 0.707107
    mix(np.array([0.2, 0.0, 0.0, 0.5]), rotors, 0, 0.0, outputs, flags, scratch)
    np.testing.assert_allclose((outputs + 1) / 2, 0.5 + 0.2 * 0.707107 * np.array([-1, 1, 1, -1]), rtol=1e-12)
    # near full thrust without airmode: thrust is reduced first (never raised), roll is kept
    mix(np.array([0.5, 0.0, 0.0, 0.9]), rotors, 0, 0.0, outputs, flags, scratch)
    thrust = (outputs + 1) / 2
    assert thrust.max() == pytest.approx(1.0) and (thrust[1] - thrust[0]) == pytest.approx(2 * 0.5 * 0.707107)
    # at zero thrust with a roll demand, airmode off: roll is given up, the flags say so
    mix(np.array([0.5, 0.0, 0.0, 0.0]), rotors, 0, 0.0, outputs, flags, scratch)
    assert np.all(outputs >= -1.0) and (flags[SAT_ROLL_POS] == 1.0 or flags[SAT_ROLL_NEG] == 1.0)
    pwm_outputs(np.array([-1.0, 0.0, 1.0, 0.3]), 1075.0, 1950.0, pwm)
    np.testing.assert_array_equal(pwm, [1075.0, 1512.0, 1950.0, math.floor(1512.5 + 0.3 * 437.5)])


# -- parameters -----------------------------------------------------------------------------------------------

def test_a_params_file_is_read_and_defaults_say_where_they_come_from(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.params"
    path.write_text("# Onboard parameters for Vehicle 1\n#\n# Vehicle-Id Component-Id Name Value Type\n"
                    "1\t1\tMC_ROLLRATE_P\t0.08\t9\n1\t1\tSYS_AUTOSTART\t4050\t6\n")
    parameters = read_parameters(path)
    assert parameters.get("MC_ROLLRATE_P") == 0.08 and parameters.get("MC_ROLLRATE_I") == 0.2
    provenance = parameters.provenance()
    assert provenance["MC_ROLLRATE_P"]["from"] == str(path)
    assert provenance["MC_ROLLRATE_I"]["from"].startswith(f"PX4 {RELEASE} default")
    path.write_text("1\t1\tMC_ROLLRATE_P\tfast\t9\n")
    with pytest.raises(UsageError, match=r"vehicle.params:1: MC_ROLLRATE_P: the value must be a number"):
        read_parameters(path)
    path.write_text("MC_ROLLRATE_P 0.1\n")
    with pytest.raises(UsageError, match=r"vehicle.params:1: expected 'vehicle component NAME value type'"):
        read_parameters(path)


# -- replayed on PX4's own logs -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def replayed() -> dict:
    if not HIL:
        pytest.skip(f"the RflyMAD PX4 logs are not in {DATA / 'rflymad'}")
    return {path.name: replay(path)[0] for path in HIL}


@needs_logs
@pytest.mark.parametrize("loop", ["rate", "attitude", "mixer"])
def test_each_loop_reproduces_px4_s_logged_output(replayed: dict, loop: str) -> None:
    """rms/σ ≤ 0.02 on every axis of every log, at most 5 % left out (the disarmed end of each log)."""
    for name, results in replayed.items():
        metrics = results[loop].metrics()
        assert metrics["excluded_fraction"] <= 0.05, (name, metrics["excluded_reasons"])
        for axis, values in metrics["axes"].items():
            assert values["rms_relative"] <= 0.02, (name, loop, axis, values)


@needs_logs
def test_the_attitude_loop_and_the_mixer_are_exact_on_the_logs(replayed: dict) -> None:
    """The attitude loop within 1e-4 rad/s at every kept sample (float32 against float64); the mixer and output
    mapping to the microsecond (PX4's truncation to a whole µs, float32 rounding at a boundary)."""
    for name, results in replayed.items():
        attitude, mixer = results["attitude"], results["mixer"]
        kept = ~attitude.excluded
        assert np.abs(attitude.replayed[kept] - attitude.logged[kept]).max() < 1e-4, name
        kept = ~mixer.excluded
        assert np.abs(mixer.replayed[kept] - mixer.logged[kept]).max() <= 1.0, name
        assert np.mean(mixer.replayed[kept] != mixer.logged[kept]) < 0.01, name


@needs_logs
def test_px4_s_integrator_law_carries_each_logged_integrator_to_the_next() -> None:
    """From each of PX4's logged integrators (rate_ctrl_status, ≈50 Hz) PX4's law carries the replayed one to
    PX4's next: equal to 1e-9 at the median sample, within 0.006 (2 % of the 0.3 limit) at 95 % of them; the
    rest are in the fault's seconds, where the land detector (logged at 1 Hz) and saturation decide."""
    from hexarotor.px4.replay import mixer_of, read_ulog, replay_rate

    for path in HIL:
        log = read_ulog(path)
        parameters = Px4Parameters(str(path), {k: float(v) for k, v in log.initial_parameters.items()})
        result = replay_rate(log, parameters, str(path), mixer_of(parameters)[1], 0,
                             parameters.get("THR_MDL_FAC"))
        replayed, logged = result.integrator[:, :3], result.integrator[:, 3:]
        assert len(logged) > 1000 and np.abs(logged).max() > 0.02, path.name  # it moves: the check can fail
        difference = np.abs(replayed - logged).max(axis=1)
        assert np.median(difference) < 1e-9 and np.percentile(difference, 95) < 0.006, path.name


@needs_logs
def test_the_rate_loop_without_its_integrator_misses(replayed: dict) -> None:
    """The check can fail: the rate loop with its integrator held at zero misses the target by far on the log
    with the largest loss (motor 1 at 0 %)."""
    from hexarotor.px4 import replay as module

    path = next(p for p in HIL if "0.0" in p.name)
    log = module.read_ulog(path)
    parameters = Px4Parameters(str(path), {k: float(v) for k, v in log.initial_parameters.items()})
    parameters.values.update({"MC_ROLLRATE_I": 0.0, "MC_PITCHRATE_I": 0.0, "MC_YAWRATE_I": 0.0})
    original = module.topic

    def no_integrator(log, name, fields, path="", instance=0):
        data = original(log, name, fields, path, instance)
        if name == "rate_ctrl_status":
            data = {k: (v if k == "timestamp" else np.zeros_like(v)) for k, v in data.items()}
        return data

    module.topic = no_integrator
    try:
        result = module.replay_rate(log, parameters, str(path))
    finally:
        module.topic = original
    worst = max(values["rms_relative"] for values in result.metrics()["axes"].values())
    assert worst > 0.05


@needs_logs
def test_px4_replay_command(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "replay.parquet"
    path = HIL[0]
    assert cli.main(["px4", "replay", str(path), "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["meets_target"] and set(report["loops"]) == {"rate", "attitude", "mixer"}
    assert report["parameters"]["MC_ROLLRATE_P"] == {"value": pytest.approx(0.08), "from": str(path)}
    import pyarrow.parquet as pq

    table = pq.read_table(out)
    for name in ("time", "logged_rate_roll", "replayed_rate_roll", "excluded_rate", "logged_mixer_4",
                 "replayed_attitude_yaw", "excluded_mixer"):
        assert name in table.column_names
    assert cli.main(["px4", "replay", str(path), "--out", str(out)]) == 2  # exists: not replaced without --force
    assert "already exists" in capsys.readouterr().err
    sil = DATA / "rflymad" / "sil_motor1_efficiency_0.0.ulg"
    if sil.exists():  # a decimated log: the comparison misses, and says so with exit code 1
        assert cli.main(["px4", "replay", str(sil), "--loop", "mixer"]) == 1
        assert "missed" in capsys.readouterr().out


def test_px4_replay_refuses_what_is_not_a_log(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "flight.ulg"
    bad.write_bytes(b"not a ulog at all")
    assert cli.main(["px4", "replay", str(bad)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "not a readable ULog" in error and "Traceback" not in error
    assert cli.main(["px4", "replay", str(tmp_path / "absent.ulg")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["px4", "replay", str(bad), "--out", str(tmp_path / "x.csv")]) == 2
    assert "must end in .parquet" in capsys.readouterr().err


# -- the position controller's thrust and attitude setpoint --------------------------------------------------

def test_the_thrust_vector_and_attitude_setpoint_known_answers() -> None:
    from hexarotor.controllers.px4.position_control import acceleration_to_thrust, thrust_limits, thrust_to_attitude

    limits = thrust_limits({"MPC_THR_MIN": 0.12, "MPC_THR_MAX": 0.9, "MPC_TILTMAX_AIR": 30.0})
    thrust, q = np.zeros(3), np.zeros(4)
    acceleration_to_thrust(np.zeros(3), 0.4, limits, thrust)  # hover: the hover thrust, straight up (NED: −z)
    np.testing.assert_allclose(thrust, [0.0, 0.0, -0.4], atol=1e-15)
    acceleration_to_thrust(np.array([20.0, 0.0, 0.0]), 0.4, limits, thrust)  # a hard push north: tilt limited
    tilt = math.atan2(math.hypot(thrust[0], thrust[1]), -thrust[2])
    assert tilt == pytest.approx(math.radians(30.0)) and thrust[0] > 0.0  # thrust towards the push
    assert -thrust[2] == pytest.approx(0.4)  # the vertical part still holds the hover
    acceleration_to_thrust(np.array([0.0, 0.0, -30.0]), 0.4, limits, thrust)  # a hard climb: MPC_THR_MAX
    np.testing.assert_allclose(thrust, [0.0, 0.0, -0.9], atol=1e-15)
    acceleration_to_thrust(np.array([0.0, 0.0, 30.0]), 0.4, limits, thrust)  # a hard descent: MPC_THR_MIN
    np.testing.assert_allclose(thrust, [0.0, 0.0, -0.12], atol=1e-15)
    collective = thrust_to_attitude(np.array([0.0, 0.0, -0.5]), 0.7, q)  # level, heading 0.7 rad
    np.testing.assert_allclose(q, [math.cos(0.35), 0.0, 0.0, math.sin(0.35)], atol=1e-15)
    assert collective == pytest.approx(-0.5)
    thrust_to_attitude(np.array([0.1, -0.2, -0.5]), -0.3, q)  # the body's z axis is −thrust
    w, x, y, z = q
    body_z = [2 * (w * y + x * z), 2 * (y * z - w * x), w * w - x * x - y * y + z * z]
    np.testing.assert_allclose(body_z, -np.array([0.1, -0.2, -0.5]) / np.linalg.norm([0.1, -0.2, -0.5]),
                               atol=1e-12)


@needs_logs
def test_the_thrust_and_attitude_setpoints_equal_px4_s_on_its_logs() -> None:
    """Each vehicle_local_position_setpoint sample (≈10 Hz) holds the acceleration setpoint and the thrust vector
    PX4 made of it; the attitude setpoint PX4 published 10–21 µs later in the same run holds q_d. The thrust from
    the acceleration (the last valid hover-thrust estimate, while flying) and q_d from the thrust and yaw equal
    PX4's."""
    from pyulog import ULog

    from hexarotor.controllers.px4.position_control import acceleration_to_thrust, thrust_limits, thrust_to_attitude

    for path in HIL:
        log = ULog(str(path))
        data = {d.name: d.data for d in log.data_list}
        setpoint, attitude = data["vehicle_local_position_setpoint"], data["vehicle_attitude_setpoint"]
        hover, landed = data["hover_thrust_estimate"], data["vehicle_land_detected"]
        limits = thrust_limits(log.initial_parameters)
        thrust, q, thrust_errors, attitude_errors = np.zeros(3), np.zeros(4), [], []
        for k, t in enumerate(setpoint["timestamp"]):
            logged = np.array([setpoint[f"thrust[{i}]"][k] for i in range(3)], dtype=float)
            i = np.searchsorted(attitude["timestamp"], t)
            thrust_to_attitude(logged, float(setpoint["yaw"][k]), q)
            q_logged = np.array([attitude[f"q_d[{n}]"][i] for n in range(4)])
            attitude_errors.append(min(np.abs(q - q_logged).max(), np.abs(q + q_logged).max()))
            j = np.searchsorted(hover["timestamp"], t, side="right") - 1
            valid = np.flatnonzero(hover["valid"][: j + 1]) if j >= 0 else []
            m = np.searchsorted(landed["timestamp"], t, side="right") - 1
            if not len(valid) or m < 0 or landed["landed"][m] or landed["maybe_landed"][m]:
                continue
            acceleration = np.array([setpoint[f"acceleration[{n}]"][k] for n in range(3)], dtype=float)
            acceleration_to_thrust(acceleration, float(hover["hover_thrust"][valid[-1]]), limits, thrust)
            thrust_errors.append(np.abs(thrust - logged).max())
        assert len(thrust_errors) > 100 and max(attitude_errors) < 1e-6, path.name
        assert np.median(thrust_errors) < 2e-4 and np.percentile(thrust_errors, 95) < 1e-3, path.name


def test_a_constant_output_replayed_exactly_is_a_match() -> None:
    from hexarotor.px4.replay import LoopReplay

    result = LoopReplay("mixer", ("1",), np.arange(3.0), np.full((3, 1), 1500.0), np.full((3, 1), 1500.0),
                        np.zeros(3, dtype=bool))
    assert result.metrics()["axes"]["1"]["rms_relative"] == 0.0
    result.replayed[1, 0] = 1501.0
    assert result.metrics()["axes"]["1"]["rms_relative"] == math.inf
