"""PX4 parameters from a QGroundControl `.params` file or a ULog, with PX4's defaults of the release the testbed's
PX4 loops follow for every parameter they read and the file leaves out; each value says where it came from."""

import math
from dataclasses import dataclass, field
from pathlib import Path

from hexarotor.errors import UsageError

#: The release the defaults (and the loops in hexarotor.controllers.px4) follow.
RELEASE = "v1.12.3"
#: Every parameter the PX4 loops read, with its default in RELEASE and the file that defines it.
DEFAULTS: dict[str, tuple[float, str]] = {
    **{f"MC_{axis}RATE_{term}": (value, "src/modules/mc_rate_control/mc_rate_control_params.c")
       for axis, gains in (("ROLL", (0.15, 0.2, 0.003, 0.0, 1.0)), ("PITCH", (0.15, 0.2, 0.003, 0.0, 1.0)),
                           ("YAW", (0.2, 0.1, 0.0, 0.0, 1.0)))
       for term, value in zip(("P", "I", "D", "FF", "K"), gains, strict=True)},
    **{name: (0.3, "src/modules/mc_rate_control/mc_rate_control_params.c")
       for name in ("MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM")},
    **{name: (value, "src/modules/mc_att_control/mc_att_control_params.c") for name, value in (
        ("MC_ROLL_P", 6.5), ("MC_PITCH_P", 6.5), ("MC_YAW_P", 2.8), ("MC_YAW_WEIGHT", 0.4),
        ("MC_ROLLRATE_MAX", 220.0), ("MC_PITCHRATE_MAX", 220.0), ("MC_YAWRATE_MAX", 200.0))},
    **{name: (value, "src/modules/mc_pos_control/mc_pos_control_params.c") for name, value in (
        ("MPC_XY_P", 0.95), ("MPC_Z_P", 1.0), ("MPC_XY_VEL_P_ACC", 1.8), ("MPC_XY_VEL_I_ACC", 0.4),
        ("MPC_XY_VEL_D_ACC", 0.2), ("MPC_Z_VEL_P_ACC", 4.0), ("MPC_Z_VEL_I_ACC", 2.0), ("MPC_Z_VEL_D_ACC", 0.0),
        ("MPC_XY_VEL_MAX", 12.0), ("MPC_Z_VEL_MAX_UP", 3.0), ("MPC_Z_VEL_MAX_DN", 1.0), ("MPC_THR_MIN", 0.12),
        ("MPC_THR_MAX", 1.0), ("MPC_THR_HOVER", 0.5), ("MPC_TILTMAX_AIR", 45.0))},
    "IMU_DGYRO_CUTOFF": (30.0, "src/modules/sensors/vehicle_angular_velocity/imu_gyro_parameters.c"),
    "MC_AIRMODE": (0.0, "src/modules/mc_att_control/mc_att_control_params.c"),
    "THR_MDL_FAC": (0.0, "src/lib/mixer/MultirotorMixer/params.c"),
    "PWM_MAIN_MIN": (1000.0, "src/drivers/pwm_out/module.yaml"),
    "PWM_MAIN_MAX": (2000.0, "src/drivers/pwm_out/module.yaml"),
    "SYS_AUTOSTART": (0.0, "src/lib/parameters/param.c"),
}


@dataclass(frozen=True)
class Px4Parameters:
    """A vehicle's parameters (`values`, as read) from `source`; `get` falls back to RELEASE's defaults and
    remembers which parameters did (`used`)."""

    source: str
    values: dict[str, float]
    used: dict[str, str] = field(default_factory=dict, compare=False)

    def get(self, name: str) -> float:
        """The parameter's value: the file's, else PX4's default of RELEASE (KeyError for one the loops don't
        read and the file lacks)."""
        if name in self.values:
            self.used[name] = self.source
            return self.values[name]
        value, where = DEFAULTS[name]
        self.used[name] = f"PX4 {RELEASE} default ({where})"
        return value

    def table(self, names) -> dict[str, float]:
        """{name: value} for `names`, through `get`."""
        return {name: self.get(name) for name in names}

    def provenance(self) -> dict[str, dict[str, object]]:
        """Every parameter read so far: its value and where it came from (for summaries)."""
        return {name: {"value": self.get(name), "from": where} for name, where in sorted(self.used.items())}


def read_parameters(path: str | Path) -> Px4Parameters:
    """Parameters from a QGroundControl `.params` file (lines `vehicle component NAME value type`, `#` comments)
    or from a ULog's initial parameters. Bad input: UsageError naming the file and line."""
    from hexarotor.px4.ulog import existing_file, read_ulog

    path = existing_file(path, "a PX4 .params file or a .ulg log")
    if path.suffix.lower() == ".ulg":
        return Px4Parameters(str(path), {k: float(v) for k, v in read_ulog(path).initial_parameters.items()})
    values: dict[str, float] = {}
    lines: dict[str, int] = {}
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise UsageError(f"{path}: cannot be read as a PX4 .params file ({error})") from None
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != 5:
            raise UsageError(f"{path}:{number}: expected 'vehicle component NAME value type' (QGroundControl's "
                             f"parameter file), got {line[:60]!r}")
        name, value = fields[2], fields[3]
        try:
            number_value = float(value)
        except ValueError:
            raise UsageError(f"{path}:{number}: {name}: the value must be a number, got {value!r}") from None
        if not math.isfinite(number_value):
            raise UsageError(f"{path}:{number}: {name}: the value must be finite, got {value!r}")
        if name in lines:
            raise UsageError(f"{path}:{number}: {name}: given twice (first on line {lines[name]})")
        values[name], lines[name] = number_value, number
    if not values:
        raise UsageError(f"{path}: no parameters (QGroundControl's .params format: 'vehicle component NAME "
                         "value type' per line)")
    return Px4Parameters(str(path), values)
