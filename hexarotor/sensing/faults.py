"""Sensor faults (`[[faults]] type = "sensor"`): a sensor's reading stuck, offset, noisier, or lost, on one axis
or all, from `start` until `end`. They act in the onboard suite's kernel (hexarotor.sensing.onboard) when the
sensor samples, after its own errors; the rotor-fault schedule does not see them (nor the metrics' post-fault
windows, which belong to rotor faults).

- `stuck`: the reading holds the value it had when the fault began;
- `offset`: `value` is added (rad/s, m/s², m, gauss or rad/s: the sensor's unit);
- `noise`: white noise of σ = `value` is added (one more row of standard normals per fault from the vehicle's seed);
- `lost`: no reading arrives (GNSS lost, ESC telemetry lost, ...); ESC telemetry may lose one rotor's (NaN).
"""

import math
from dataclasses import dataclass

#: Sensors a fault may name: (suite sensor, first value of the reading it changes, values it may change; -1: the
#: rotor count).
FAULTY_SENSORS: dict[str, tuple[str, int, int]] = {
    "gyroscope": ("imu", 0, 3), "accelerometer": ("imu", 3, 3), "gnss": ("gnss", 0, 3),
    "mocap": ("mocap", 0, 3), "barometer": ("barometer", 0, 1), "magnetometer": ("magnetometer", 0, 3),
    "esc": ("esc", 0, -1),
}
MODES = ("stuck", "offset", "noise", "lost")
AXES = ("x", "y", "z", "all")


@dataclass(frozen=True)
class SensorFault:
    """`sensor` (a FAULTY_SENSORS name) in `mode` (MODES) on `axis` (0…2, a rotor index 0…N−1 for `esc`, or −1:
    all) by `value`, from `start` until `end` (s)."""

    sensor: str
    mode: str
    axis: int
    value: float
    start: float
    end: float = math.inf

    def __post_init__(self) -> None:
        if self.sensor not in FAULTY_SENSORS:
            raise ValueError(f"sensor must be one of {', '.join(FAULTY_SENSORS)}, got {self.sensor!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not self.end > self.start >= 0.0:
            raise ValueError("need start ≥ 0 and end > start")
        if self.mode == "noise" and not self.value >= 0.0:
            raise ValueError("a noise fault's value is a σ ≥ 0")

    def describe(self) -> str:
        """One line for the fault_start event."""
        where = "all axes" if self.axis < 0 else (f"rotor {self.axis + 1}" if self.sensor == "esc"
                                                  else f"axis {'xyz'[self.axis]}")
        what = {"stuck": "stuck", "offset": f"offset by {self.value:g}", "noise": f"noisier by σ {self.value:g}",
                "lost": "lost"}[self.mode]
        return f"sensor {self.sensor}: {what} ({where})" if self.mode != "lost" else f"sensor {self.sensor}: lost"
