"""The compiled model of an airframe with a scenario's vehicle overrides: the rotor table, edited, then built with
mujoco.MjSpec (hexarotor.vehicle.builder). Everything the controller needs (m, J, B) is read back from the compiled
model (hexarotor.vehicle.properties).
"""

import math
from dataclasses import dataclass, replace
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np

from hexarotor.vehicle.airframe import (
    MIN_INERTIA,
    MIN_MASS,
    Airframe,
    at_distance,
    gear_problem,
    hub_distance,
    load_airframe,
    with_tilted_axis,
)
from hexarotor.vehicle.builder import ROOT_JOINT, VEHICLE_BODY, rotor_actuator, rotor_site, scene_spec

#: The shipped MJCF files (the repository's models/, installed as the package data `hexarotor.models`), written
#: from the airframes by the builder for MuJoCo's viewer; the testbed builds its models from the tables.
MODELS_DIR = Path(str(files("hexarotor.models")))
__all__ = ["MIN_INERTIA", "MIN_MASS", "MODELS_DIR", "VEHICLE_BODY", "VehicleError", "VehicleOverrides",
           "apply_overrides", "build_model", "build_spec", "rotor_actuator", "rotor_site"]
#: Ranges of the vehicle parameters the model accepts (SI). Below the minima MuJoCo's own checks (mjMINVAL) or the
#: geometry (arms collapsing into the hub) fail; above the maxima B loses rank to round-off.
MIN_ARM_LENGTH, MAX_ARM_LENGTH = 0.01, 1000.0
MAX_DRAG_COEFFICIENT = 10.0  # m


class VehicleError(ValueError):
    """A vehicle parameter the model cannot take: `key` names it (a VehicleOverrides field, or "" for the
    vehicle as a whole) and `reason` says why and what is allowed."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}" if key else reason)
        self.key = key
        self.reason = reason


@dataclass(frozen=True)
class VehicleOverrides:
    """A scenario's [vehicle] replacements on top of its airframe's table; None keeps the table's value.

    tilt_deg: magnitude of every rotor's tilt about its arm (deg; each rotor keeps its sign). arm_length: distance
    of every hub from the centre of mass (m). mass: kg. inertia: principal moments (kg·m², three values).
    drag_coefficient: every rotor's torque ratio (m, drag torque per newton). max_thrust: N per rotor.
    thrust_limits: False removes the thrust clamp (the thesis's ideal actuators). motor_time_constant: s, 0 = no lag.
    """

    tilt_deg: float | None = None
    arm_length: float | None = None
    mass: float | None = None
    inertia: tuple[float, float, float] | None = None
    drag_coefficient: float | None = None
    max_thrust: float | None = None
    thrust_limits: bool | None = None
    motor_time_constant: float | None = None

    def __post_init__(self) -> None:
        def number(key: str, value: float | None, ok: bool, allowed: str) -> None:
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value) and ok):
                raise VehicleError(key, f"must be {allowed}, got {value!r}")

        number("tilt_deg", self.tilt_deg, self.tilt_deg is not None and 0.0 <= self.tilt_deg < 90.0,
               "a number in [0, 90) deg")
        number("arm_length", self.arm_length,
               self.arm_length is not None and MIN_ARM_LENGTH <= self.arm_length <= MAX_ARM_LENGTH,
               f"a number in [{MIN_ARM_LENGTH:g}, {MAX_ARM_LENGTH:g}] m")
        number("mass", self.mass, self.mass is not None and self.mass >= MIN_MASS, f"a number ≥ {MIN_MASS:g} kg")
        number("drag_coefficient", self.drag_coefficient,
               self.drag_coefficient is not None and 0.0 <= self.drag_coefficient <= MAX_DRAG_COEFFICIENT,
               f"a number in [0, {MAX_DRAG_COEFFICIENT:g}] m")
        number("max_thrust", self.max_thrust, self.max_thrust is not None and self.max_thrust > 0.0,
               "a number > 0 N")
        number("motor_time_constant", self.motor_time_constant,
               self.motor_time_constant is not None and self.motor_time_constant >= 0.0, "a number ≥ 0 s")
        if self.inertia is not None:
            moments = tuple(self.inertia)
            if len(moments) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) and v >= MIN_INERTIA
                                            for v in moments):
                raise VehicleError("inertia", f"must be three numbers ≥ {MIN_INERTIA:g} kg·m², got {self.inertia!r}")
            for i, moment in enumerate(moments):
                others = sum(moments) - moment
                if moment > others * (1.0 + 1e-12):
                    raise VehicleError(
                        "inertia",
                        f"{list(moments)} is not a physical body: each principal moment must be at most the sum of "
                        f"the other two (moment {i + 1} is {moment:g} > {others:g})",
                    )


def apply_overrides(airframe: Airframe, overrides: VehicleOverrides) -> Airframe:
    """The airframe with a scenario's [vehicle] overrides on top (None keeps the table's value).

    tilt_deg replaces the magnitude of every rotor's tilt about its arm, keeping its sign (only for tables that
    give their rotors by tilt_deg); arm_length moves every hub along its own direction from the centre of mass to
    that distance; the others replace the value of the body or of every rotor."""
    rotors = list(airframe.rotors)
    if overrides.tilt_deg is not None:
        if any(r.tilt_deg is None or r.tilt_deg == 0.0 for r in rotors):
            raise VehicleError("tilt_deg", f"airframe {airframe.name!r} gives its rotors' axes, not tilts about their "
                                           "arms: edit the airframe's table instead")
        rotors = [replace(r, tilt_deg=math.copysign(overrides.tilt_deg, r.tilt_deg)) for r in rotors]
    if overrides.arm_length is not None:
        central = [i + 1 for i, r in enumerate(rotors) if hub_distance(r) < MIN_ARM_LENGTH]
        if central:
            raise VehicleError("arm_length", f"airframe {airframe.name!r} has rotor {central[0]} at the centre of mass "
                                             "(no arm to lengthen): edit the airframe's table instead")
        rotors = [at_distance(r, overrides.arm_length) for r in rotors]
    speed = [i + 1 for i, r in enumerate(rotors) if r.motor == "speed"]
    for key, value, where in (("max_thrust", overrides.max_thrust, "speed_max"),
                              ("drag_coefficient", overrides.drag_coefficient, "torque_coefficient"),
                              ("motor_time_constant", overrides.motor_time_constant,
                               "time_constant_up and time_constant_down"),
                              ("thrust_limits", False if overrides.thrust_limits is False else None, "speed_max")):
        if value is not None and speed:
            raise VehicleError(key, f"airframe {airframe.name!r} has rotor-speed motors (rotor {speed[0]}), whose "
                                    f"value follows from the motor: edit {where} in the airframe's table")
    changes = {}
    if overrides.drag_coefficient is not None:
        changes["torque_ratio"] = overrides.drag_coefficient
    if overrides.max_thrust is not None:
        changes["thrust_max"] = overrides.max_thrust
    if overrides.motor_time_constant is not None:
        changes["time_constant"] = overrides.motor_time_constant
    rotors = [replace(r, **changes) for r in rotors]
    # The axis follows a changed tilt or arm (a rotor given by its tilt derives its axis from both).
    rotors = [with_tilted_axis(r) for r in rotors]
    result = replace(airframe, rotors=tuple(rotors))
    if overrides.mass is not None:
        result = replace(result, mass=overrides.mass)
    if overrides.inertia is not None:
        result = replace(result, inertia=tuple(tuple(float(x) for x in row) for row in np.diag(overrides.inertia)))
    if overrides.thrust_limits is not None:
        result = replace(result, thrust_limits=overrides.thrust_limits)
    if overrides.max_thrust is not None and any(r.thrust_min >= overrides.max_thrust for r in result.rotors):
        raise VehicleError("max_thrust", f"{overrides.max_thrust!r} N must exceed every rotor's thrust_min")
    moved = [key for key in ("arm_length", "tilt_deg") if getattr(overrides, key) is not None]
    if moved:  # the table's gear was checked against its own rotors, not against the moved ones
        problem = gear_problem(result.landing_gear, result.rotors, result.visual)
        if problem is not None:
            value = getattr(overrides, moved[0])
            raise VehicleError(moved[0], f"airframe {airframe.name!r} with {moved[0]} = {value!r}: its "
                                         f"landing_gear.{problem[0]}: {problem[1]}")
    return result


def build_spec(overrides: VehicleOverrides = VehicleOverrides(), airframe: Airframe | None = None) -> mujoco.MjSpec:
    """The scene's MjSpec of `airframe` (default: the thesis hexarotor) with the overrides applied (not
    compiled)."""
    airframe = load_airframe() if airframe is None else airframe
    return scene_spec(apply_overrides(airframe, overrides))


def build_model(overrides: VehicleOverrides = VehicleOverrides(), airframe: Airframe | None = None) -> mujoco.MjModel:
    """Compile the scene of `airframe` (default: the thesis hexarotor) with the overrides applied. Each call returns
    a fresh, independent MjModel.

    Raises VehicleError naming the key for overrides the table cannot take, and when MuJoCo refuses the result
    (the checks before it should make that rare)."""
    airframe = load_airframe() if airframe is None else airframe
    spec = build_spec(overrides, airframe)  # VehicleError of an override: its own key and reason
    try:
        model = spec.compile()
    except ValueError as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise VehicleError("", f"MuJoCo cannot compile this vehicle: {first_line}") from None
    damping = airframe.angular_damping
    if any(damping):
        # per-axis damping of the free joint's body rates (MJCF gives one damping for all six dofs: set here)
        root = model.joint(ROOT_JOINT).dofadr[0]
        model.dof_damping[root + 3:root + 6] = damping
    return model
