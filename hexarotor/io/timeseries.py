"""The time-series log: every control step of a flight as one row of a Parquet file, for analysis in pandas,
polars, MATLAB or R (`hexarotor run --log FILE.parquet`, and a campaign's `log` runs).

Columns (SI; world frame unless stated):
- `time` (s);
- `x`, `y`, `z` (m), `vx`, `vy`, `vz` (m/s): the true centre of mass and its velocity;
- `roll`, `pitch`, `yaw` (rad, ZYX Euler angles), `body_rate_x`, `body_rate_y`, `body_rate_z` (rad/s, body frame);
- `reference_x`, `reference_y`, `reference_z` (m), `reference_roll`, `reference_pitch`, `reference_yaw` (rad);
- per rotor i = 1…N: `rotor_speed_i` (rad/s at the row's time; NaN for a thrust_lag rotor), `thrust_command_i`
  (N, the allocator's, before limits), `thrust_delivered_i` (N: the impulse MuJoCo applied over the step divided
  by its length), `effectiveness_i` (the true Λ), `effectiveness_estimate_i` (Λ̂, NaN without one), `saturated_i`
  (1 where the command was clipped);
- `wrench_desired_fx` … `_mz` and `wrench_delivered_fx` … `_mz` (N, N·m; body frame, about the centre of mass);
- `lyapunov` (the V the allocator's proof uses).

The file is written to a temporary name beside its target, a row group per engine chunk, and renamed at the end:
an interrupted or diverged flight leaves a complete file of the steps it flew, never a truncated one. Its schema
metadata holds the scenario's name, the airframe and the column units.
"""

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from hexarotor.engine.log import LogChunk

AXES = ("x", "y", "z")
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")
#: Per-rotor columns: (log field, column prefix, unit).
ROTOR_COLUMNS = (("rotor_speed", "rotor_speed", "rad/s"), ("thrust_command", "thrust_command", "N"),
                 ("thrust_delivered", "thrust_delivered", "N"), ("effectiveness", "effectiveness", "1"),
                 ("effectiveness_estimate", "effectiveness_estimate", "1"), ("saturated", "saturated", "1"))


def sensor_unit(column: str) -> str:
    """The unit of one of the onboard sensors' columns (hexarotor.sensing.onboard), from its name."""
    angular = ("roll", "pitch", "yaw")
    if column.startswith(("imu_gyro_", "estimate_gyroscope_bias_", "estimate_std_gyroscope_bias_")):
        return "rad/s"
    if column.startswith(("imu_accel_", "estimate_accelerometer_bias_", "estimate_std_accelerometer_bias_")):
        return "m/s^2"
    if column.startswith("rotor_speed_measured_"):
        return "rad/s"
    if column.startswith("magnetometer_"):
        return "gauss"
    if column.endswith(angular):
        return "rad"
    if column.endswith(("_vx", "_vy", "_vz")):
        return "m/s"
    return "m"


def column_plan(rotors: int, sensor_columns: tuple[str, ...] = ()) -> list[tuple[str, str, int, str]]:
    """(column, log field, index within the field, unit) of every column, in file order; the sensor model's own
    columns (`sensor_columns`, the onboard suite's readings and estimate) end it."""
    plan = [("time", "time", 0, "s")]
    plan += [(axis, "position", i, "m") for i, axis in enumerate(AXES)]
    plan += [(f"v{axis}", "velocity", i, "m/s") for i, axis in enumerate(AXES)]
    plan += [(name, "attitude", i, "rad") for i, name in enumerate(("roll", "pitch", "yaw"))]
    plan += [(f"body_rate_{axis}", "angular_velocity", i, "rad/s") for i, axis in enumerate(AXES)]
    plan += [(f"reference_{axis}", "reference_position", i, "m") for i, axis in enumerate(AXES)]
    plan += [(f"reference_{name}", "reference_attitude", i, "rad")
             for i, name in enumerate(("roll", "pitch", "yaw"))]
    for field, prefix, unit in ROTOR_COLUMNS:
        plan += [(f"{prefix}_{i + 1}", field, i, unit) for i in range(rotors)]
    plan += [(f"wrench_desired_{c}", "wrench_desired", i, "N" if i < 3 else "N m") for i, c in enumerate(WRENCH)]
    plan += [(f"wrench_delivered_{c}", "wrench_delivered", i, "N" if i < 3 else "N m") for i, c in enumerate(WRENCH)]
    plan.append(("lyapunov", "lyapunov", 0, "1"))
    plan += [(column, column, 0, sensor_unit(column)) for column in sensor_columns]
    return plan


def _alive(pid: int) -> bool:
    """True when a process of this id runs (or may: one of another user's)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def remove_stale_partials(path: Path) -> list[Path]:
    """Remove the partial files (`.NAME.PID.partial`) that earlier writers of `path` left when they were killed
    (`kill -9`, a crash: no footer, so not readable) and whose process is gone; returns the removed files. A partial
    of a process that still runs is kept (it may be writing)."""
    removed = []
    for partial in Path(path).parent.glob(f".{Path(path).name}.*.partial"):
        pid = partial.name[len(Path(path).name) + 2:-len(".partial")]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            try:
                partial.unlink()
                removed.append(partial)
            except OSError:
                pass
    return removed


class TimeSeriesLog:
    """A log sink (hexarotor.engine.simulation.LogSink) writing the Parquet file at `path` (see the module): into
    the hidden `.NAME.PID.partial` beside it while the flight goes, renamed to `path` at its end (partials that
    killed writers left are removed first: `removed_partials`)."""

    def __init__(self, path: Path, rotors: int, metadata: dict[str, str] | None = None,
                 sensor_columns: tuple[str, ...] = ()) -> None:
        self.path = Path(path)
        self.removed_partials = remove_stale_partials(self.path)
        self.plan = column_plan(rotors, sensor_columns)
        units = {name: unit for name, _, _, unit in self.plan}
        meta = {"hexarotor": json.dumps({**(metadata or {}), "units": units})}
        self.schema = pa.schema([(name, pa.float64()) for name, _, _, _ in self.plan], metadata=meta)
        self.temporary = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
        self.writer: pq.ParquetWriter | None = None
        self.rows = 0

    def add(self, chunk: LogChunk) -> None:
        """Append the chunk's rows as a row group."""
        if self.writer is None:
            self.writer = pq.ParquetWriter(self.temporary, self.schema, compression="zstd")
        rows = chunk.rows
        columns = {}
        for name, field, index, _ in self.plan:
            columns[name] = np.ascontiguousarray(chunk.column(field)[:rows].reshape(rows, -1)[:, index])
        self.writer.write_table(pa.table(columns, schema=self.schema))
        self.rows += rows

    def event(self, event) -> None:
        """Events go to the summary, not to the time series."""

    def close(self) -> None:
        """Finish the file and move it to its name (an empty flight writes a file with no rows)."""
        if self.writer is None:
            self.writer = pq.ParquetWriter(self.temporary, self.schema, compression="zstd")
        self.writer.close()
        os.replace(self.temporary, self.path)

    def discard(self) -> None:
        """Remove the partial file (the flight could not start)."""
        if self.writer is not None:
            self.writer.close()
        self.temporary.unlink(missing_ok=True)


def read_timeseries(path: Path) -> "pa.Table":
    """The table of a time-series log."""
    return pq.read_table(path)
