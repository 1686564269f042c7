"""A PX4 flight log (ULog) as a testbed time-series log (docs/timeseries.md), for `hexarotor plot` and for reading
beside a simulated flight: `hexarotor log import FILE.ulg --out FILE.parquet`.

One row per `vehicle_attitude` sample (the estimator's output, PX4's fastest state topic). Every other column holds
its topic's last sample at the row's time (NaN before its first). Frames are the testbed's: PX4's NED world and FRD
body are turned by π about x, so world x is north, y west, z up, and (x, y, z)_FRD → (x, −y, −z)_FLU for every body
vector; ZYX angles become (roll, −pitch, −yaw). Columns without a counterpart in a log (thrusts in newtons, the
effectiveness, the wrench, the Lyapunov function) are NaN; PX4's own signals keep PX4's names and units."""

import json
import math
from pathlib import Path

import numpy as np

from hexarotor.errors import UsageError
from hexarotor.io.outputs import write_table_atomically
from hexarotor.physics.state import euler_from_quaternion
from hexarotor.px4.ulog import held, read_ulog, topic

#: The log's own columns (after the testbed's), from PX4's topics: (column, topic, field, scale, FRD → FLU sign).
OWN = (
    *((f"control_{axis}", "actuator_controls_0", f"control[{i}]", 1.0, 1.0)
      for i, axis in enumerate(("roll", "pitch", "yaw", "thrust"))),
    *((f"rate_setpoint_{axis}", "vehicle_rates_setpoint", name, 1.0, sign)
      for axis, name, sign in (("x", "roll", 1.0), ("y", "pitch", -1.0), ("z", "yaw", -1.0))),
    *((f"imu_gyro_{axis}", "sensor_combined", f"gyro_rad[{i}]", 1.0, sign)
      for i, (axis, sign) in enumerate((("x", 1.0), ("y", -1.0), ("z", -1.0)))),
    *((f"imu_accel_{axis}", "sensor_combined", f"accelerometer_m_s2[{i}]", 1.0, sign)
      for i, (axis, sign) in enumerate((("x", 1.0), ("y", -1.0), ("z", -1.0)))),
)
#: The testbed's columns a log fills: (column, topic, field, sign of the FRD/NED → FLU/up turn).
STATE = (
    ("x", "vehicle_local_position", "x", 1.0), ("y", "vehicle_local_position", "y", -1.0),
    ("z", "vehicle_local_position", "z", -1.0),
    ("vx", "vehicle_local_position", "vx", 1.0), ("vy", "vehicle_local_position", "vy", -1.0),
    ("vz", "vehicle_local_position", "vz", -1.0),
    ("body_rate_x", "vehicle_angular_velocity", "xyz[0]", 1.0),
    ("body_rate_y", "vehicle_angular_velocity", "xyz[1]", -1.0),
    ("body_rate_z", "vehicle_angular_velocity", "xyz[2]", -1.0),
    ("reference_x", "vehicle_local_position_setpoint", "x", 1.0),
    ("reference_y", "vehicle_local_position_setpoint", "y", -1.0),
    ("reference_z", "vehicle_local_position_setpoint", "z", -1.0),
    ("reference_roll", "vehicle_attitude_setpoint", "roll_body", 1.0),
    ("reference_pitch", "vehicle_attitude_setpoint", "pitch_body", -1.0),
    ("reference_yaw", "vehicle_attitude_setpoint", "yaw_body", -1.0),
)


def ulog_columns(path: str | Path, rotors: int) -> tuple[dict[str, np.ndarray], dict]:
    """The columns of a ULog in the testbed's schema for an airframe of `rotors` rotors, and its metadata
    (parameters, info, messages, the log's first timestamp)."""
    path = Path(path)
    log = read_ulog(path)
    where = str(path)
    attitude = topic(log, "vehicle_attitude", [f"q[{i}]" for i in range(4)], where)
    stamps = attitude["timestamp"]
    if len(stamps) == 0:
        raise UsageError(f"{path}: vehicle_attitude has no samples: nothing to import")
    columns: dict[str, np.ndarray] = {"time": (stamps - stamps[0]) * 1e-6}
    quaternions = np.column_stack([attitude[f"q[{i}]"] for i in range(4)])
    angles = np.empty((len(stamps), 3))
    for row, q in enumerate(quaternions):  # the project's one quaternion → ZYX conversion
        euler_from_quaternion(q, angles[row])
    state = {name: sign * held(log, topic_name, field, stamps, where, absent_ok=True)
             for name, topic_name, field, sign in STATE}
    for name in ("x", "y", "z", "vx", "vy", "vz"):
        columns[name] = state[name]
    columns["roll"], columns["pitch"], columns["yaw"] = angles[:, 0], -angles[:, 1], -angles[:, 2]
    for name in ("body_rate_x", "body_rate_y", "body_rate_z", "reference_x", "reference_y", "reference_z",
                 "reference_roll", "reference_pitch", "reference_yaw"):
        columns[name] = state[name]
    nan = np.full(len(stamps), np.nan)
    for i in range(1, rotors + 1):
        rpm = held(log, "esc_status", f"esc[{i - 1}].esc_rpm", stamps, where, absent_ok=True)
        columns[f"rotor_speed_{i}"] = rpm * (2.0 * math.pi / 60.0)
        for prefix in ("thrust_command", "thrust_delivered", "effectiveness", "effectiveness_estimate",
                       "saturated"):
            columns[f"{prefix}_{i}"] = nan
    for axis in ("fx", "fy", "fz", "mx", "my", "mz"):
        columns[f"wrench_desired_{axis}"] = nan
        columns[f"wrench_delivered_{axis}"] = nan
    columns["lyapunov"] = nan
    for name, topic_name, field, scale, sign in OWN:
        columns[name] = sign * scale * held(log, topic_name, field, stamps, where, absent_ok=True)
    for i in range(1, rotors + 1):
        columns[f"pwm_{i}"] = held(log, "actuator_outputs", f"output[{i - 1}]", stamps, where, absent_ok=True)
    metadata = {"source": "ulog", "file": path.name, "log_start_us": int(stamps[0]),
                "parameters": {k: float(v) for k, v in log.initial_parameters.items()},
                "info": {k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in log.msg_info_dict.items()},
                "messages": [[round((m.timestamp - stamps[0]) * 1e-6, 6), m.log_level_str(), m.message]
                             for m in log.logged_messages],
                "allocation": f"PX4 log {path.stem}", "rotors": rotors}
    return columns, metadata


def import_ulog(path: str | Path, out: Path, rotors: int) -> int:
    """Write the ULog at `path` as a Parquet time-series log at `out` (atomically); returns the rows written."""
    import pyarrow as pa

    columns, metadata = ulog_columns(path, rotors)
    table = pa.table({name: pa.array(values, type=pa.float64()) for name, values in columns.items()})
    write_table_atomically(out, table.replace_schema_metadata({"hexarotor": json.dumps(metadata)}), "zstd")
    return table.num_rows
