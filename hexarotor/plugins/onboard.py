"""The onboard sensor suite's plug-in (`[sensors] type = "onboard"` and its sub-tables, hexarotor.sensing.onboard)
and the keys of each sensor. The flight's checks (rates against the control rate, latencies against the flight,
the IMU inside the vehicle, a position source for the filter) are in hexarotor.scenario.sensing."""

import math
from collections.abc import Mapping
from typing import Any

from hexarotor.plugins.builtin import END, START  # (registered before this module is imported)
from hexarotor.plugins.registry import OptionError, Plugin, register
from hexarotor.scenario.schema import Field
from hexarotor.sensing.faults import AXES, FAULTY_SENSORS, MODES, SensorFault
from hexarotor.sensing.imu import ImuErrors
from hexarotor.sensing.imu_parts import IMU_PARTS
from hexarotor.sensing.onboard import (
    BarometerSensor,
    EscTelemetry,
    Estimator,
    GnssSensor,
    ImuSensor,
    MagnetometerSensor,
    MocapSensor,
    OnboardSensors,
)


def _rate(default: float | None, doc: str) -> Field:
    return Field("number", default=default, low=0.0, low_open=True, unit="Hz",
                 doc=doc + " (at most the control rate; sampled at control steps)")


LATENCY_DOC = "how old a reading is when it arrives (rounded to whole control steps)"
DENSITY = {"low": 0.0}
KALIBR = "Kalibr's name; default: the part's"
CLIPPED = "|reading| clipped here (inf: none); default: the part's"
COUNT = "one count (0: none); default: the part's"
IMU_KEYS: dict[str, Field] = {
    "part": Field("string", default="ideal", choices=tuple(IMU_PARTS),
                  doc="a part's datasheet values for every key left out (ideal: no errors)"),
    "update_rate": _rate(None, "samples per second; default: the control rate"),
    "latency": Field("number", default=0.0, low=0.0, unit="s", doc=LATENCY_DOC),
    "position": Field("vector", default=(0.0, 0.0, 0.0), low=-100.0, high=100.0, unit="m",
                      doc="body frame, from the centre of mass (inside the vehicle)"),
    "orientation_deg": Field("vector", default=(0.0, 0.0, 0.0), low=-360.0, high=360.0, unit="deg",
                             doc="the IMU frame's ZYX angles from the body frame"),
    "gyroscope_noise_density": Field("number", default=None, **DENSITY, high=1.0, unit="rad/s/√Hz", doc=KALIBR),
    "gyroscope_random_walk": Field("number", default=None, **DENSITY, high=1.0, unit="rad/s²/√Hz", doc=KALIBR),
    "accelerometer_noise_density": Field("number", default=None, **DENSITY, high=10.0, unit="m/s²/√Hz",
                                         doc=KALIBR),
    "accelerometer_random_walk": Field("number", default=None, **DENSITY, high=10.0, unit="m/s³/√Hz", doc=KALIBR),
    "turn_on_bias": Field("vector", default=(0.0,) * 6, length=6, low=-100.0, high=100.0, unit="rad/s, m/s²",
                          doc="the bias at the start: gyroscope x y z, accelerometer x y z (IMU frame)"),
    "scale_factor": Field("vector", default=(0.0,) * 6, length=6, low=-0.5, high=0.5,
                          doc="fractions: 0.01 reads 1 % high"),
    "misalignment_deg": Field("vector", default=(0.0,) * 6, length=6, low=-10.0, high=10.0, unit="deg",
                              doc="small rotations of the sensing axes: gyroscope x y z, accelerometer x y z"),
    "gyroscope_range": Field("number", default=None, low=0.0, low_open=True, allow_inf=True, unit="rad/s",
                             doc=CLIPPED),
    "accelerometer_range": Field("number", default=None, low=0.0, low_open=True, allow_inf=True, unit="m/s²",
                                 doc=CLIPPED),
    "rotor_imbalance": Field("number_or_numbers", default=0.0, low=0.0, high=1e-2, unit="kg·m",
                             doc="each rotor's mass imbalance (one value for all, or one per rotor): a force u ω² "
                                 "turning with the rotor, which the accelerometer sees (rotor-speed motors)"),
    "gyroscope_resolution": Field("number", default=None, low=0.0, high=1.0, unit="rad/s", doc=COUNT),
    "accelerometer_resolution": Field("number", default=None, low=0.0, high=10.0, unit="m/s²", doc=COUNT),
}
GNSS_KEYS: dict[str, Field] = {
    "update_rate": _rate(10.0, "fixes per second"),
    "latency": Field("number", default=0.1, low=0.0, unit="s", doc=LATENCY_DOC),
    "position_noise_std": Field("vector", default=(0.3, 0.3, 0.5), low=0.0, high=1e3, scalar_ok=True, unit="m",
                                doc="σ of each world coordinate"),
    "velocity_noise_std": Field("vector", default=(0.05, 0.05, 0.1), low=0.0, high=1e3, scalar_ok=True, unit="m/s",
                                doc="σ of each world component"),
    "position_random_walk": Field("number", default=0.01, low=0.0, high=100.0, unit="m/√s",
                                  doc="the slow wander of the fix (a random walk per axis)"),
}
MOCAP_KEYS: dict[str, Field] = {
    "update_rate": _rate(200.0, "poses per second"),
    "latency": Field("number", default=0.005, low=0.0, unit="s", doc=LATENCY_DOC),
    "position_noise_std": Field("number", default=0.0005, low=0.0, high=10.0, unit="m",
                                doc="σ of each world coordinate"),
    "attitude_noise_std_deg": Field("number", default=0.1, low=0.0, high=90.0, unit="deg",
                                    doc="σ of a rotation per body axis"),
    "dropout_probability": Field("number", default=0.0, low=0.0, high=1.0, high_open=True,
                                 doc="the chance a pose is lost"),
}
BAROMETER_KEYS: dict[str, Field] = {
    "update_rate": _rate(50.0, "readings per second"),
    "latency": Field("number", default=0.0, low=0.0, unit="s", doc=LATENCY_DOC),
    "noise_std": Field("number", default=0.1, low=0.0, high=1e3, unit="m", doc="σ of the altitude"),
    "drift_random_walk": Field("number", default=0.005, low=0.0, high=100.0, unit="m/√s",
                               doc="the offset's random walk"),
}
MAGNETOMETER_KEYS: dict[str, Field] = {
    "update_rate": _rate(50.0, "readings per second"),
    "latency": Field("number", default=0.0, low=0.0, unit="s", doc=LATENCY_DOC),
    "noise_std": Field("number", default=0.005, low=0.0, high=10.0, unit="gauss", doc="σ per axis"),
    "field": Field("vector", default=(0.21, 0.0, -0.42), low=-10.0, high=10.0, unit="gauss",
                   doc="the world field (x north: yaw is the heading from x)"),
}
ESC_KEYS: dict[str, Field] = {
    "update_rate": _rate(500.0, "telemetry frames per second"),
    "latency": Field("number", default=0.0, low=0.0, unit="s", doc=LATENCY_DOC),
    "noise_std": Field("number", default=2.0, low=0.0, high=1e4, unit="rad/s", doc="σ of each rotor's speed"),
    "resolution": Field("number", default=0.0, low=0.0, high=1e3, unit="rad/s", doc="one count (0: none)"),
}
#: The sub-tables of [sensors] type = "onboard", each absent unless given.
SENSOR_TABLES: dict[str, dict[str, Field]] = {
    "imu": IMU_KEYS, "gnss": GNSS_KEYS, "mocap": MOCAP_KEYS, "barometer": BAROMETER_KEYS,
    "magnetometer": MAGNETOMETER_KEYS, "esc": ESC_KEYS,
}


def imu_sensor(v: Mapping[str, Any], control_rate: float) -> ImuSensor:
    """The IMU of its [sensors.imu] keys (a part's values where a key is left out)."""
    part = IMU_PARTS[v["part"]]

    def chosen(key: str, ideal: float) -> float:
        return v[key] if v[key] is not None else part.get(key, ideal)

    errors = ImuErrors(
        gyroscope_noise_density=chosen("gyroscope_noise_density", 0.0),
        gyroscope_random_walk=chosen("gyroscope_random_walk", 0.0),
        accelerometer_noise_density=chosen("accelerometer_noise_density", 0.0),
        accelerometer_random_walk=chosen("accelerometer_random_walk", 0.0),
        turn_on_bias=v["turn_on_bias"], scale_factor=v["scale_factor"],
        misalignment=tuple(math.radians(a) for a in v["misalignment_deg"]),
        gyroscope_range=chosen("gyroscope_range", math.inf),
        accelerometer_range=chosen("accelerometer_range", math.inf),
        gyroscope_resolution=chosen("gyroscope_resolution", 0.0),
        accelerometer_resolution=chosen("accelerometer_resolution", 0.0),
    )
    rate = v["update_rate"] if v["update_rate"] is not None else control_rate
    return ImuSensor(errors, rate, v["latency"], v["position"], v["orientation_deg"], v["rotor_imbalance"])


def onboard_sensors(v: Mapping[str, Any], control_rate: float, rotors: int, estimator: Estimator,
                    mass: float = 1.0) -> OnboardSensors:
    """The suite of [sensors] type = "onboard"'s sub-tables (validated), for a flight at `control_rate` Hz."""
    gnss, mocap, barometer, magnetometer, esc = (v[name] for name in ("gnss", "mocap", "barometer", "magnetometer",
                                                                      "esc"))
    return OnboardSensors(
        control_period=1.0 / control_rate, rotors=rotors, mass=mass,
        imu=imu_sensor(v["imu"], control_rate) if v["imu"] is not None else None,
        gnss=GnssSensor(**gnss) if gnss is not None else None,
        mocap=MocapSensor(mocap["update_rate"], mocap["latency"], mocap["position_noise_std"],
                          math.radians(mocap["attitude_noise_std_deg"]), mocap["dropout_probability"])
        if mocap is not None else None,
        barometer=BarometerSensor(**barometer) if barometer is not None else None,
        magnetometer=MagnetometerSensor(**magnetometer) if magnetometer is not None else None,
        esc=EscTelemetry(**esc) if esc is not None else None,
        estimator=estimator,
    )


register(Plugin(
    "sensors", "onboard",
    "an IMU, GNSS, motion capture, barometer, magnetometer and ESC telemetry at their own rates and latencies "
    "(sub-tables, each present or absent), read by the [estimator]",
    # Built by the scenario's parser, which knows the control rate and the rotor count (hexarotor.scenario.sensing).
    lambda v, context: dict(v),
    {name: Field("table", default=None, fields=tuple(keys.items()), doc=f"[sensors.{name}]")
     for name, keys in SENSOR_TABLES.items()},
))


def _sensor_fault(v: Mapping[str, Any], context: Any) -> SensorFault:
    axis = v["axis"]
    if v["sensor"] == "esc":
        if axis not in ("all",) and not (isinstance(axis, str) and axis.isdigit() and int(axis) >= 1):
            raise OptionError("axis", f'for esc, a rotor number ("1", "2", …) or "all", got "{axis}"')
        index = -1 if axis == "all" else int(axis) - 1
    else:
        if axis not in AXES:
            raise OptionError("axis", f"must be one of {', '.join(repr(a) for a in AXES)}, got {axis!r}")
        index = -1 if axis == "all" else AXES.index(axis)
    if v["mode"] == "lost" and index >= 0 and v["sensor"] != "esc":
        raise OptionError("axis", f'a lost {v["sensor"]} loses its whole reading: "all" (one rotor\'s telemetry '
                                  'may be lost alone: sensor = "esc")')
    if not v["end"] > v["start"]:
        raise OptionError("end", f"{v['end']!r} s must be after start ({v['start']!r} s)")
    if v["mode"] == "noise" and v["value"] < 0.0:
        raise OptionError("value", "a noise fault's value is a σ ≥ 0")
    return SensorFault(v["sensor"], v["mode"], index, v["value"], v["start"], v["end"])


register(Plugin(
    "fault", "sensor",
    "a sensor of the onboard suite stuck, offset, noisier or lost from `start` until `end` (hexarotor.sensing.faults)",
    _sensor_fault,
    {
        "sensor": Field("string", choices=tuple(FAULTY_SENSORS), doc="which reading"),
        "mode": Field("string", choices=MODES, doc="stuck (held), offset (+ value), noise (+ σ = value), lost"),
        "axis": Field("string", default="all",
                      doc='"x", "y", "z" or "all"; for esc a rotor number as a string ("1") or "all"'),
        "value": Field("number", default=0.0, low=-1e6, high=1e6,
                       doc="the offset or the σ, in the sensor's unit (rad/s, m/s², m, gauss)"),
        "start": START,
        "end": END,
    },
))
