"""The scenario's onboard sensors and estimator: `[sensors] type = "onboard"` with its sub-tables and the
`[estimator]` table, built for the flight and checked against it (rates the engine can honour, latencies shorter
than the flight, the IMU inside the vehicle, ESC telemetry only of rotor-speed motors, a position source for the
filter). Each problem is one line naming the key (hexarotor.scenario.schema.Validator)."""

import math
from dataclasses import replace
from typing import Any

import numpy as np

from hexarotor.plugins.onboard import onboard_sensors
from hexarotor.scenario.schema import Field, Validator
from hexarotor.sensing.faults import FAULTY_SENSORS
from hexarotor.sensing.onboard import MAX_LATENCY_STEPS, SENSORS, Estimator, OnboardSensors
from hexarotor.vehicle.airframe import Airframe

ESTIMATOR_KEYS: dict[str, Field] = {
    "type": Field("string", default="truth", choices=("truth", "ekf"),
                  doc="truth: the controllers get the true state; ekf: the error-state Kalman filter's estimate"),
    "initial": Field("string", default="measured", choices=("measured", "exact"),
                     doc="measured: roll and pitch from the first accelerometer sample, the rest from the launch "
                         "point; exact: the true state and biases"),
    "covariance_rate": Field("number", default=100.0, low=0.0, low_open=True, unit="Hz",
                             doc="how often the covariance is propagated (PX4's EKF2: 100 Hz)"),
    "initial_position_std": Field("number", default=0.5, low=0.0, high=1e3, unit="m", doc="1σ at the start"),
    "initial_velocity_std": Field("number", default=0.5, low=0.0, high=1e3, unit="m/s", doc="1σ at the start"),
    "initial_attitude_std_deg": Field("vector", default=(2.0, 2.0, 10.0), low=0.0, high=180.0, unit="deg",
                                      doc="1σ at the start, about the body axes"),
    "initial_gyroscope_bias_std": Field("number", default=0.02, low=0.0, high=10.0, unit="rad/s",
                                        doc="1σ at the start"),
    "initial_accelerometer_bias_std": Field("number", default=0.2, low=0.0, high=100.0, unit="m/s²",
                                            doc="1σ at the start"),
}


def estimator(check: Validator, table: Any) -> Estimator:
    """The [estimator] table."""
    v = check.section(check.table(table, "estimator"), "estimator.", ESTIMATOR_KEYS)
    return Estimator(v["type"], v["initial"], v["covariance_rate"], v["initial_position_std"],
                     v["initial_velocity_std"], tuple(math.radians(a) for a in v["initial_attitude_std_deg"]),
                     v["initial_gyroscope_bias_std"], v["initial_accelerometer_bias_std"])


def vehicle_extent(airframe: Airframe) -> float:
    """The vehicle's reach from its centre of mass (m): its farthest rotor hub."""
    return float(np.max(np.linalg.norm(airframe.positions(), axis=1)))


def onboard(check: Validator, kind: str, values: Any, table: Any, control_rate: float, duration: float,
            airframe: Airframe, mass: float | None = None) -> OnboardSensors | None:
    """The onboard suite when [sensors] type = "onboard" (None for another type), with the [estimator] `table`;
    refuses what the flight cannot honour."""
    chosen = estimator(check, table)
    if kind != "onboard":
        if chosen.kind != "truth":
            check.fail("estimator.type", f'"{chosen.kind}" needs [sensors] type = "onboard" (it reads the onboard '
                                         f'sensors), got type = "{kind}"')
        return None
    present = [name for name in SENSORS if values[name] is not None]
    if not present:
        check.fail("sensors", 'type = "onboard" needs at least one sensor table: '
                              + ", ".join(f"[sensors.{name}]" for name in SENSORS))
    for name in present:
        sub = values[name]
        rate = sub["update_rate"] if sub["update_rate"] is not None else control_rate
        if rate > control_rate * (1 + 1e-9):
            check.fail(f"sensors.{name}.update_rate",
                       f"{rate:g} Hz is above the control rate {control_rate:g} Hz (simulation.control_rate): the "
                       "sensors sample at control steps; at most the control rate")
        latency = sub["latency"]
        if latency >= duration:
            check.fail(f"sensors.{name}.latency", f"{latency:g} s is not shorter than the flight ({duration:g} s): "
                                                  "no reading would ever arrive")
        if round(latency * control_rate) > MAX_LATENCY_STEPS:
            check.fail(f"sensors.{name}.latency", f"{latency:g} s is more than {MAX_LATENCY_STEPS} control steps at "
                                                  f"{control_rate:g} Hz")
    if values["imu"] is not None:
        reach = vehicle_extent(airframe)
        distance = float(np.linalg.norm(values["imu"]["position"]))
        if distance > reach:
            check.fail("sensors.imu.position", f"{distance:.3g} m from the centre of mass is outside the vehicle "
                                               f"(its farthest rotor hub is {reach:.3g} m away)")
    lagging = [i + 1 for i, rotor in enumerate(airframe.rotors) if rotor.motor != "speed"]
    if values["imu"] is not None and lagging and any(np.atleast_1d(values["imu"]["rotor_imbalance"])):
        check.fail("sensors.imu.rotor_imbalance", f"rotor(s) {lagging} of the airframe are thrust_lag motors, which "
                                                  'have no speed to turn an imbalance: vibration needs motor = "speed"')
    if values["esc"] is not None:
        if lagging:
            check.fail("sensors.esc", f"rotor(s) {lagging} of the airframe are thrust_lag motors, which have no "
                                      'speed to report: ESC telemetry needs motor = "speed"')
    if chosen.kind == "ekf":
        if values["imu"] is None:
            check.fail("estimator.type", '"ekf" propagates with the IMU: add [sensors.imu]')
        if values["gnss"] is None and values["mocap"] is None:
            check.fail("estimator.type", '"ekf" needs a position source: add [sensors.gnss] or [sensors.mocap]')
        field = values["magnetometer"]["field"] if values["magnetometer"] is not None else (1.0, 0.0, 0.0)
        if math.hypot(field[0], field[1]) <= 0.0:
            check.fail("sensors.magnetometer.field", "has no horizontal part: it gives no heading")
        if chosen.covariance_rate > control_rate * (1 + 1e-9):
            check.fail("estimator.covariance_rate", f"{chosen.covariance_rate:g} Hz is above the control rate "
                                                    f"{control_rate:g} Hz")
    if values["imu"] is not None:
        imbalance = values["imu"]["rotor_imbalance"]
        if isinstance(imbalance, tuple) and len(imbalance) != airframe.rotor_count:
            check.fail("sensors.imu.rotor_imbalance", f"has {len(imbalance)} values; the airframe has "
                                                      f"{airframe.rotor_count} rotors (or give one value for all)")
    return onboard_sensors(values, control_rate, airframe.rotor_count, chosen,
                           mass if mass is not None else airframe.mass)


def with_sensor_faults(check: Validator, sensors: Any, faults: tuple) -> OnboardSensors:
    """The onboard suite with its sensor faults ((key, SensorFault) pairs), each of a sensor the suite has."""
    for key, fault in faults:
        if not isinstance(sensors, OnboardSensors):
            check.fail(f"{key}.type", 'a sensor fault needs [sensors] type = "onboard"')
        suite_sensor = FAULTY_SENSORS[fault.sensor][0]
        if getattr(sensors, suite_sensor) is None:
            check.fail(f"{key}.sensor", f'"{fault.sensor}" is not on the vehicle: add [sensors.{suite_sensor}]')
        if fault.sensor == "esc" and fault.axis >= sensors.rotors:
            check.fail(f"{key}.axis", f"rotor {fault.axis + 1} does not exist: the vehicle has {sensors.rotors}")
        if fault.sensor == "barometer" and fault.axis > 0:
            check.fail(f"{key}.axis", 'the barometer has one axis: "x" or "all"')
    return replace(sensors, faults=tuple(fault for _, fault in faults))
