"""The known answer for the testbed's PX4 loops: each loop fed the inputs PX4 logged, its output compared with
PX4's logged output sample by sample (`hexarotor px4 replay FILE.ulg`).

- `rate` (hexarotor.controllers.px4.rate_control): vehicle_rates_setpoint, vehicle_angular_velocity and
  vehicle_angular_acceleration → actuator_controls_0[0..2]. The output and its gyro sample share a
  `timestamp_sample`; the setpoint is the last one published before the output. The integrator is taken from
  `rate_ctrl_status` at each of its samples (published in the same run as the output that follows it) and
  integrated with PX4's law between them; the mixer's saturation (replayed on the previous logged controls) stops
  it on an axis.
- `attitude` (…attitude_control): vehicle_attitude and vehicle_attitude_setpoint → vehicle_rates_setpoint, each
  input its last sample published before the output.
- `mixer` (…mixer): actuator_controls_0 → actuator_outputs (PWM), the controls the last published before the
  outputs.

A sample is left out (`excluded_<loop>`, with its reason counted) where the comparison would not be of the loop:
before the first integrator sample (rate), where the loop was not running (disarmed, or its control mode off),
across a gap in the log (longer than PX4's 20 ms dt bound), where an input has no sample yet. An estimator
reset turns the attitude setpoint in use, as mc_att_control does. `rms_relative` is the RMS difference over the
logged output's standard deviation (included samples).
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexarotor.controllers.px4.attitude_control import attitude_control_update, attitude_gains
from hexarotor.controllers.px4.geometries import AUTOSTART_MIXERS, mixer_rows
from hexarotor.controllers.px4.mixer import SATURATION_SIZE, mix, pwm_outputs
from hexarotor.controllers.px4.rate_control import DT_MAX, loop_dt, rate_control_update, rate_gains
from hexarotor.errors import UsageError
from hexarotor.estimation.quaternion import quaternion_product
from hexarotor.px4.parameters import Px4Parameters
from hexarotor.px4.ulog import has_topic, held, latest, read_ulog, topic

LOOPS = ("rate", "attitude", "mixer")
AXES = ("roll", "pitch", "yaw")
#: Target of the issue that brought the replay (full-rate logs): rms_relative per axis, excluded fraction.
TARGET_RMS_RELATIVE, TARGET_EXCLUDED = 0.02, 0.05
#: pwm_out_sim's output range (µs), which a log in the loop (SYS_HITL = 1, or PX4_SITL) has instead of PWM_MAIN_*.
HITL_PWM_MIN, HITL_PWM_MAX = 1000.0, 2000.0
RATE_PARAMETERS = (*(f"MC_{a}RATE_{t}" for a in ("ROLL", "PITCH", "YAW") for t in ("P", "I", "D", "FF", "K")),
                   "MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM")
ATTITUDE_PARAMETERS = ("MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_YAW_WEIGHT", "MC_ROLLRATE_MAX",
                       "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")


@dataclass
class LoopReplay:
    """One loop's comparison: times (s, the log's output timestamps), logged and replayed outputs (samples ×
    axes), the excluded samples and why."""

    loop: str
    axes: tuple[str, ...]
    time: np.ndarray
    logged: np.ndarray
    replayed: np.ndarray
    excluded: np.ndarray
    reasons: dict[str, int] = field(default_factory=dict)
    #: The rate loop's integrator at each rate_ctrl_status sample: replayed (3), then PX4's (3).
    integrator: np.ndarray | None = None

    def exclude(self, where: np.ndarray, reason: str) -> None:
        """Leave out the samples `where` (a mask) not left out yet, counting them under `reason`."""
        new = where & ~self.excluded
        if new.any():
            self.reasons[reason] = self.reasons.get(reason, 0) + int(new.sum())
            self.excluded |= new

    def metrics(self) -> dict:
        """Per axis: rms, max (absolute difference) and rms_relative; the excluded fraction and its reasons."""
        kept = ~self.excluded
        axes = {}
        for i, axis in enumerate(self.axes):
            difference = self.replayed[kept, i] - self.logged[kept, i]
            spread = float(np.std(self.logged[kept, i])) if kept.any() else float("nan")
            rms = float(np.sqrt(np.mean(difference ** 2))) if kept.any() else float("nan")
            axes[axis] = {"rms": rms, "max": float(np.max(np.abs(difference))) if kept.any() else float("nan"),
                          # a constant logged output replayed exactly is a perfect match, not an undefined one
                          "rms_relative": rms / spread if spread > 0.0 else (0.0 if rms == 0.0 else float("inf"))}
        return {"samples": len(self.time), "excluded": int(self.excluded.sum()),
                "excluded_fraction": float(self.excluded.mean()) if len(self.time) else 0.0,
                "excluded_reasons": dict(self.reasons), "axes": axes}


def _same_sample(times: np.ndarray, at: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Whether `times[index]` (an index from searchsorted) is exactly each of `at`."""
    if len(times) == 0:
        return np.zeros(len(at), dtype=bool)
    return (index < len(times)) & (times[np.minimum(index, len(times) - 1)] == at)


def replay_rate(log, parameters: Px4Parameters, path: str = "", mixer_rotors: np.ndarray | None = None,
                airmode: int = 0, thrust_factor: float = 0.0, synchronise: bool = True) -> LoopReplay:
    """The rate loop replayed on a ULog (see the module). `synchronise` False: the integrator is never taken from
    rate_ctrl_status (it starts at zero and follows PX4's law alone); either way `integrator` holds, at each
    rate_ctrl_status sample, the replayed integrator and PX4's (samples × 6)."""
    gains = rate_gains(parameters.table(RATE_PARAMETERS))
    out = topic(log, "actuator_controls_0", ["timestamp_sample", *[f"control[{i}]" for i in range(4)]], path)
    rates = topic(log, "vehicle_angular_velocity", ["timestamp_sample", "xyz[0]", "xyz[1]", "xyz[2]"], path)
    accel = topic(log, "vehicle_angular_acceleration", ["timestamp_sample", "xyz[0]", "xyz[1]", "xyz[2]"], path)
    setpoint = topic(log, "vehicle_rates_setpoint", ["roll", "pitch", "yaw"], path)
    status = topic(log, "rate_ctrl_status", ["rollspeed_integ", "pitchspeed_integ", "yawspeed_integ"], path)
    n = len(out["timestamp"])
    sample = out["timestamp_sample"]
    rate_index = np.searchsorted(rates["timestamp_sample"], sample)
    accel_index = np.searchsorted(accel["timestamp_sample"], sample)
    setpoint_index = latest(setpoint["timestamp"], out["timestamp"])
    logged = np.column_stack([out[f"control[{i}]"] for i in range(3)])
    result = LoopReplay("rate", AXES, out["timestamp"] * 1e-6, logged, np.full((n, 3), np.nan),
                        np.zeros(n, dtype=bool))
    matched = (_same_sample(rates["timestamp_sample"], sample, rate_index)
               & _same_sample(accel["timestamp_sample"], sample, accel_index))
    landed = (held(log, "vehicle_land_detected", "landed", out["timestamp"], path, 1.0)
              + held(log, "vehicle_land_detected", "maybe_landed", out["timestamp"], path, 1.0)) > 0.0
    armed = held(log, "actuator_armed", "armed", out["timestamp"], path, 0.0) > 0.0
    # each integrator sample belongs to the run whose output follows it (published just before it)
    owner = np.searchsorted(out["timestamp"], status["timestamp"], side="left")
    synced = np.full(n, -1)
    synced[owner[owner < n]] = np.flatnonzero(owner < n)
    saturation = np.zeros((n, 6))
    if mixer_rotors is not None:  # what the mixer reported for the previous controls, as the rate loop reads it
        flags, outputs = np.zeros(SATURATION_SIZE), np.zeros(len(mixer_rotors) // 4)
        scratch = np.zeros_like(outputs)
        controls = np.column_stack([out[f"control[{i}]"] for i in range(4)])
        for k in range(1, n):
            mix(controls[k - 1], mixer_rotors, airmode, thrust_factor, outputs, flags, scratch)
            saturation[k] = flags[:6]
    integral, torque = np.zeros(3), np.zeros(3)
    started = not synchronise
    compared: list[tuple[float, ...]] = []
    for k in range(n):
        if matched[k] and setpoint_index[k] >= 0:
            r, a = rate_index[k], accel_index[k]
            omega = np.array([rates["xyz[0]"][r], rates["xyz[1]"][r], rates["xyz[2]"][r]])
            alpha = np.array([accel["xyz[0]"][a], accel["xyz[1]"][a], accel["xyz[2]"][a]])
            s = setpoint_index[k]
            omega_sp = np.array([setpoint["roll"][s], setpoint["pitch"][s], setpoint["yaw"][s]])
            omega_sp = np.where(np.isfinite(omega_sp), omega_sp, omega)
            dt = loop_dt(sample[k], sample[k - 1]) if k > 0 else DT_MAX
            if not armed[k]:
                integral[:] = 0.0
            rate_control_update(omega, omega_sp, alpha, dt, bool(landed[k]), gains, saturation[k], integral, torque)
            result.replayed[k] = torque
        if synced[k] >= 0:  # PX4's own integrator after this run
            j = synced[k]
            logged_integral = (status["rollspeed_integ"][j], status["pitchspeed_integ"][j],
                               status["yawspeed_integ"][j])
            compared.append((*integral, *logged_integral))
            if synchronise:
                integral[:] = logged_integral
            started = True
        if not started:
            result.excluded[k] = True
    result.reasons["before the first rate_ctrl_status sample"] = int(result.excluded.sum())
    result.exclude(~matched, "no gyro sample with the output's timestamp_sample")
    result.exclude(setpoint_index < 0, "no rate setpoint yet")
    result.exclude(~armed, "disarmed")
    gap = np.zeros(n, dtype=bool)
    gap[1:] = np.diff(sample) * 1e-6 > DT_MAX
    result.exclude(gap, "a gap in the log (longer than PX4's 20 ms bound on dt)")
    if not result.reasons.get("before the first rate_ctrl_status sample"):
        result.reasons.pop("before the first rate_ctrl_status sample", None)
    result.integrator = np.array(compared).reshape(-1, 6)
    return result


def replay_attitude(log, parameters: Px4Parameters, path: str = "") -> LoopReplay:
    """The attitude loop replayed on a ULog (see the module)."""
    gains = attitude_gains(parameters.table(ATTITUDE_PARAMETERS))
    out = topic(log, "vehicle_rates_setpoint", ["roll", "pitch", "yaw"], path)
    attitude = topic(log, "vehicle_attitude", [f"q[{i}]" for i in range(4)] + ["quat_reset_counter"]
                     + [f"delta_q_reset[{i}]" for i in range(4)], path)
    setpoint = topic(log, "vehicle_attitude_setpoint", [f"q_d[{i}]" for i in range(4)] + ["yaw_sp_move_rate"],
                     path)
    n = len(out["timestamp"])
    at = latest(attitude["timestamp"], out["timestamp"])
    sp = latest(setpoint["timestamp"], out["timestamp"])
    logged = np.column_stack([out[a] for a in AXES])
    result = LoopReplay("attitude", AXES, out["timestamp"] * 1e-6, logged, np.full((n, 3), np.nan),
                        np.zeros(n, dtype=bool))
    # an estimator reset (quat_reset_counter moves) turns the setpoint in use by its delta_q_reset, unless the
    # setpoint is newer than the attitude (mc_att_control: adaptAttitudeSetpoint)
    counter = attitude["quat_reset_counter"]
    resets = np.flatnonzero(np.diff(counter) != 0) + 1
    deltas = np.column_stack([attitude[f"delta_q_reset[{i}]"] for i in range(4)])
    rates = np.zeros(3)
    for k in range(n):
        if at[k] < 0 or sp[k] < 0:
            continue
        q = np.array([attitude[f"q[{i}]"][at[k]] for i in range(4)])
        qd = np.array([setpoint[f"q_d[{i}]"][sp[k]] for i in range(4)])
        for r in resets[(attitude["timestamp"][resets] > setpoint["timestamp"][sp[k]]) & (resets <= at[k])]:
            turned = np.empty(4)
            quaternion_product(deltas[r], qd, turned)
            qd = turned
        attitude_control_update(q, qd, setpoint["yaw_sp_move_rate"][sp[k]], gains, rates)
        result.replayed[k] = rates
    result.exclude((at < 0) | (sp < 0), "no attitude or attitude setpoint yet")
    enabled = held(log, "vehicle_control_mode", "flag_control_attitude_enabled", out["timestamp"], path, 0.0)
    armed = held(log, "actuator_armed", "armed", out["timestamp"], path, 0.0)
    result.exclude((enabled == 0.0) | (armed == 0.0), "the attitude loop was off (disarmed, or its mode)")
    gap = np.zeros(n, dtype=bool)
    gap[1:] = np.diff(out["timestamp"]) * 1e-6 > DT_MAX
    result.exclude(gap, "a gap in the log (longer than PX4's 20 ms bound on dt)")
    return result


def mixer_of(parameters: Px4Parameters, path: str = "") -> tuple[str, np.ndarray]:
    """The mixer geometry SYS_AUTOSTART names, and its rotor rows."""
    autostart = int(parameters.get("SYS_AUTOSTART"))
    if autostart not in AUTOSTART_MIXERS:
        known = ", ".join(str(a) for a in sorted(AUTOSTART_MIXERS))
        raise UsageError(f"{path}: SYS_AUTOSTART {autostart}: not an airframe whose mixer the testbed knows "
                         f"(known: {known})")
    geometry = AUTOSTART_MIXERS[autostart]
    return geometry, mixer_rows(geometry)


def simulated_outputs(log, parameters: Px4Parameters) -> bool:
    """Whether the log's outputs are pwm_out_sim's (software or hardware in the loop), not a board's PWM."""
    return parameters.values.get("SYS_HITL", 0.0) == 1.0 or log.msg_info_dict.get("ver_hw") == "PX4_SITL"


def replay_mixer(log, parameters: Px4Parameters, path: str = "") -> LoopReplay:
    """The mixer and output mapping replayed on a ULog (see the module)."""
    _, rotors = mixer_of(parameters, path)
    count = len(rotors) // 4
    airmode, factor = int(parameters.get("MC_AIRMODE")), parameters.get("THR_MDL_FAC")
    if simulated_outputs(log, parameters):  # pwm_out_sim's range, not the board's
        low, high = HITL_PWM_MIN, HITL_PWM_MAX
    else:
        low, high = parameters.get("PWM_MAIN_MIN"), parameters.get("PWM_MAIN_MAX")
    out = topic(log, "actuator_outputs", [f"output[{i}]" for i in range(count)], path)
    controls = topic(log, "actuator_controls_0", [f"control[{i}]" for i in range(4)], path)
    n = len(out["timestamp"])
    index = latest(controls["timestamp"], out["timestamp"])
    logged = np.column_stack([out[f"output[{i}]"] for i in range(count)])
    result = LoopReplay("mixer", tuple(str(i + 1) for i in range(count)), out["timestamp"] * 1e-6, logged,
                        np.full((n, count), np.nan), np.zeros(n, dtype=bool))
    outputs, flags, scratch, pwm = np.zeros(count), np.zeros(SATURATION_SIZE), np.zeros(count), np.zeros(count)
    for k in range(n):
        if index[k] < 0:
            continue
        u = np.array([controls[f"control[{i}]"][index[k]] for i in range(4)])
        mix(u, rotors, airmode, factor, outputs, flags, scratch)
        pwm_outputs(outputs, low, high, pwm)
        result.replayed[k] = pwm
    result.exclude(index < 0, "no actuator controls yet")
    armed = held(log, "actuator_armed", "armed", out["timestamp"], path, 0.0)
    result.exclude(armed == 0.0, "disarmed")
    return result


def replay(path: str | Path, loops=LOOPS) -> tuple[dict[str, LoopReplay], Px4Parameters]:
    """Every asked loop replayed on the ULog at `path`, and the parameters used."""
    path = Path(path)
    log = read_ulog(path)
    parameters = Px4Parameters(str(path), {k: float(v) for k, v in log.initial_parameters.items()})
    results = {}
    for loop in loops:
        if loop == "rate":
            rotors = mixer_of(parameters, str(path))[1] if has_topic(log, "actuator_outputs") else None
            results[loop] = replay_rate(log, parameters, str(path), rotors, int(parameters.get("MC_AIRMODE")),
                                        parameters.get("THR_MDL_FAC"))
        elif loop == "attitude":
            results[loop] = replay_attitude(log, parameters, str(path))
        elif loop == "mixer":
            results[loop] = replay_mixer(log, parameters, str(path))
        else:
            raise UsageError(f"--loop: {loop!r} is not a loop (allowed: {', '.join(LOOPS)})")
    return results, parameters
