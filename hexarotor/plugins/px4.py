"""PX4's stack as plug-ins: `[controller] type = "px4"` (PX4 v1.12.3's position, attitude and rate loops with the
vehicle's parameters from a .params file or a ULog) and `[allocation] type = "px4_mixer"` (PX4 v1.12.3's mixer on
the stack's normalised controls). docs/px4.md."""

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hexarotor.controllers.px4.plugin_objects import (
    STACK_PARAMETERS,
    Px4Controller,
    Px4MixerAllocator,
    vehicle_geometry,
)
from hexarotor.errors import UsageError
from hexarotor.plugins.registry import BuildContext, OptionError, Plugin, register
from hexarotor.px4.parameters import Px4Parameters, read_parameters
from hexarotor.scenario.schema import Field


def _geometry(context: BuildContext, key: str) -> str:
    geometry = vehicle_geometry(context.vehicle.allocation_matrix)
    if geometry is None:
        raise OptionError(key, "needs a vehicle PX4's v1.12.3 mixers fly (so far quad_x, in PX4's motor order: "
                               "x500, quadrotor_x); this airframe's allocation matrix matches none")
    return geometry


def _parameters(path: str | None) -> Px4Parameters:
    if path is None:
        return Px4Parameters("PX4 v1.12.3 defaults", {})
    if not Path(path).is_file():
        raise OptionError("parameters", f"{path}: no such file (a QGroundControl .params file or a .ulg log; a "
                                        "relative path is taken from the scenario file's folder)")
    try:
        return read_parameters(path)
    except UsageError as error:
        raise OptionError("parameters", str(error)) from None


def _px4(v: Mapping[str, Any], context: BuildContext) -> Px4Controller:
    geometry = _geometry(context, "type")
    rate = 1.0 / context.control_period
    for key in ("position_rate", "attitude_rate"):
        if v[key] > rate * (1 + 1e-9):
            raise OptionError(key, f"{v[key]:g} Hz is above the control rate ({rate:g} Hz)")
    if v["position_rate"] > v["attitude_rate"]:
        raise OptionError("position_rate", f"{v['position_rate']:g} Hz is above attitude_rate "
                                           f"({v['attitude_rate']:g} Hz): PX4's outer loop is the slower one")
    parameters = _parameters(v["parameters"])
    values = parameters.table(STACK_PARAMETERS)
    return Px4Controller(context.vehicle.allocation_matrix, context.vehicle.thrust_max, geometry,
                         context.control_period, values, v["position_rate"], v["attitude_rate"],
                         parameters.provenance())


register(Plugin(
    "controller", "px4",
    "PX4 v1.12.3's multicopter stack: position P and velocity PID, quaternion attitude, rate PID with its "
    "anti-windup, from PX4's parameters (docs/px4.md)",
    _px4,
    {
        "parameters": Field("string", default=None, doc="a QGroundControl .params file or a .ulg log whose "
                                                        "parameters the stack flies (relative to the scenario "
                                                        "file's folder); default: PX4 v1.12.3's"),
        "position_rate": Field("number", default=100.0, low=1.0, unit="Hz",
                               doc="the position and velocity loop's rate (mc_pos_control)"),
        "attitude_rate": Field("number", default=250.0, low=1.0, unit="Hz",
                               doc="the attitude loop's rate (mc_att_control); the rate loop runs at every step"),
    },
))


def _mixer(v: Mapping[str, Any], context: BuildContext) -> Px4MixerAllocator:
    """The mixer with PX4's defaults; build_simulation hands it the px4 controller's THR_MDL_FAC and MC_AIRMODE."""
    geometry = _geometry(context, "type")
    return Px4MixerAllocator(context.vehicle.allocation_matrix, context.vehicle.thrust_max, geometry, 0.0, 0)


register(Plugin(
    "allocation", "px4_mixer",
    "PX4 v1.12.3's multirotor mixer on the px4 controller's normalised controls (its MC_AIRMODE, THR_MDL_FAC)",
    _mixer,
))
