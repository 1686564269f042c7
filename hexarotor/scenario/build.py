"""Assemble a runnable Simulation from a Scenario: model + controller + allocator + references + faults."""

import math
import weakref

import mujoco
import numpy as np

from hexarotor.engine.simulation import InitialState, Simulation, SimulationSettings
from hexarotor.faults.schedule import FaultSchedule
from hexarotor.physics.ground import standing_state
from hexarotor.physics.state import euler_from_quaternion
from hexarotor.plugins.registry import BuildContext, OptionError, options_for, plugin
from hexarotor.scenario.parse import Scenario
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle import VehicleProperties, read_vehicle
from hexarotor.vehicle.model import VehicleError, VehicleOverrides, apply_overrides, build_model
from hexarotor.vehicle.model_error import believed_vehicle

INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def checked_vehicle(model: mujoco.MjModel, overrides: VehicleOverrides, airframe: str = "") -> VehicleProperties:
    """The vehicle of `model`, if it is fully actuated (rank 6) or flat (rank 4 on Fz, Mx, My, Mz); else
    VehicleError naming the overridden geometry key that made it so (tilt, arm length or drag coefficient), or the
    airframe."""
    vehicle = read_vehicle(model)
    problem = vehicle.actuation_problem()
    if problem:
        changed = [k for k in ("tilt_deg", "arm_length", "drag_coefficient") if getattr(overrides, k) is not None]
        if not changed and airframe:
            raise VehicleError("airframe", f"{airframe}: {problem}")
        raise VehicleError(changed[0] if len(changed) == 1 else "", problem)
    return vehicle


#: The [model_error] key behind each vehicle parameter of the believed vehicle.
MODEL_ERROR_KEYS = {"tilt_deg": "tilt_error_deg", "arm_length": "arm_length_error", "mass": "mass_scale",
                    "inertia": "inertia_scale"}


def _believed(model: mujoco.MjModel, scenario: Scenario) -> VehicleProperties:
    """The vehicle the plug-ins are built from, or a ScenarioError naming the [model_error] key that made it
    impossible (refused by the model, or not fully actuated)."""
    try:
        vehicle = believed_vehicle(model, apply_overrides(scenario.airframe, scenario.vehicle), scenario.model_error)
        problem = None if scenario.model_error.exact else vehicle.actuation_problem()
    except VehicleError as error:
        key, problem = MODEL_ERROR_KEYS.get(error.key, ""), error.reason
    else:
        changed = [k for k, v in (("tilt_error_deg", scenario.model_error.tilt_error_deg),
                                  ("arm_length_error", scenario.model_error.arm_length_error)) if v]
        key = changed[0] if len(changed) == 1 else ""
    if problem:
        where = f"model_error.{key}" if key else "model_error"
        raise ScenarioError(f"{scenario.source}: {where}: the believed vehicle: {problem}")
    return vehicle


def _check_faults(model: mujoco.MjModel, scenario: Scenario) -> None:
    """What a `[[faults]]` entry cannot ask of this vehicle and control rate: a rotor stuck at a thrust it cannot
    deliver, or an oscillation not slower than half the control rate (the fault is sampled once per control step
    and would alias). ScenarioError naming the entry and the key."""
    nyquist = 0.5 * scenario.control_rate
    vehicle = None
    for n, fault in enumerate(scenario.faults.faults, start=1):
        if fault.mode == "oscillate" and fault.frequency >= nyquist:  # at half the rate, sin(πk) = 0 at every step
            raise ScenarioError(f"{scenario.source}: faults[{n}].frequency: {fault.frequency!r} Hz is not below half "
                                f"the control rate ({nyquist!r} Hz; simulation.control_rate)")
        if fault.mode == "hold" and not math.isnan(fault.value):
            vehicle = read_vehicle(model) if vehicle is None else vehicle
            physics = vehicle.rotor_physics
            for rotor in fault.rotors:
                if not physics.speed_rotors[rotor - 1]:
                    raise ScenarioError(f"{scenario.source}: faults[{n}].speed: rotor {rotor} has no rotor-speed "
                                        'motor (its airframe\'s motor is "thrust_lag"); give thrust (N) instead')
                low, high = physics.speed_min[rotor - 1], physics.speed_max[rotor - 1]
                if not low <= fault.value <= high:
                    raise ScenarioError(f"{scenario.source}: faults[{n}].speed: {fault.value!r} rad/s is outside "
                                        f"rotor {rotor}'s range {float(low)!r} to {float(high)!r} rad/s")
        if fault.mode == "sluggish":
            vehicle = read_vehicle(model) if vehicle is None else vehicle
            lags = vehicle.rotor_physics.time_constant_up + vehicle.rotor_physics.time_constant_down
            idle = [r for r in fault.rotors if lags[r - 1] == 0.0]
            if idle:
                raise ScenarioError(f"{scenario.source}: faults[{n}].rotors: rotor {idle[0]} has no motor lag "
                                    "(time_constant = 0): a sluggish fault would change nothing")
        if fault.mode != "stuck":
            continue
        vehicle = read_vehicle(model) if vehicle is None else vehicle
        for rotor in fault.rotors:
            low, high = vehicle.thrust_min[rotor - 1], vehicle.thrust_max[rotor - 1]
            if not low <= fault.value <= high:
                raise ScenarioError(f"{scenario.source}: faults[{n}].thrust: {fault.value!r} N is outside rotor "
                                    f"{rotor}'s range {float(low)!r} to {float(high)!r} N (vehicle.max_thrust)")


def _flown_faults(faults: FaultSchedule, model: mujoco.MjModel) -> FaultSchedule:
    """The schedule as the vehicle's rotor stage flies it (FaultSchedule.for_rotors)."""
    if not any(f.mode == "stuck" for f in faults.faults):
        return faults
    physics = read_vehicle(model).rotor_physics
    return faults.for_rotors(physics.speed_rotors, physics.thrust_coefficient)


def build_model_for(scenario: Scenario) -> mujoco.MjModel:
    """The scenario's vehicle, compiled, with its timestep and integrator. Raises ScenarioError (naming the
    scenario and the vehicle key) for a vehicle MuJoCo refuses or that is not fully actuated."""
    try:
        model = build_model(scenario.vehicle, scenario.airframe)
        checked_vehicle(model, scenario.vehicle, scenario.airframe.source or scenario.airframe.name)
    except VehicleError as error:
        key = f"vehicle.{error.key}" if error.key else "vehicle"
        raise ScenarioError(f"{scenario.source}: {key}: {error.reason}") from None
    model.opt.timestep = scenario.timestep
    model.opt.integrator = INTEGRATORS[scenario.integrator]
    return model


_STANDING: "weakref.WeakKeyDictionary[mujoco.MjModel, np.ndarray]" = weakref.WeakKeyDictionary()


def initial_state(scenario: Scenario, model: mujoco.MjModel) -> InitialState:
    """The scenario's initial state; for `on_ground`, the vehicle standing on its gear at the file's x and y and
    yaw (its height and pose settled by MuJoCo's contacts with the motors at idle, once per model)."""
    if not scenario.on_ground:
        return InitialState(scenario.initial_position, scenario.initial_velocity, scenario.initial_attitude,
                            scenario.initial_angular_velocity)
    if model not in _STANDING:
        vehicle = read_vehicle(model)
        _STANDING[model] = standing_state(model, vehicle.landing_gear, vehicle.idle_thrust(), vehicle.actuator_ids)
    standing = _STANDING[model]
    attitude = np.empty(3)
    euler_from_quaternion(standing[3:7], attitude)  # level (a gear with feet of one height), or as it settled
    x, y, _ = scenario.initial_position
    yaw = scenario.initial_attitude[2]
    return InitialState((x, y, float(standing[2])), (0.0, 0.0, 0.0),
                        (float(attitude[0]), float(attitude[1]), float(attitude[2]) + yaw), (0.0, 0.0, 0.0),
                        on_ground=True)


def _paired_with_px4(scenario: Scenario, controller, allocator):
    """The px4_mixer allocation mixes the px4 controller's normalised controls, with its parameters."""
    from hexarotor.controllers.px4.plugin_objects import Px4Controller, Px4MixerAllocator

    if not isinstance(allocator, Px4MixerAllocator):
        return allocator
    if not isinstance(controller, Px4Controller):
        raise ScenarioError(f"{scenario.source}: allocation.type: px4_mixer mixes the px4 controller's normalised "
                            f"controls, and the controller is {scenario.controller}; use [controller] type = "
                            "\"px4\", or another allocation")
    return Px4MixerAllocator(controller.allocation_matrix, controller.thrust_max, controller.geometry,
                             controller.parameters["THR_MDL_FAC"], int(controller.parameters["MC_AIRMODE"]))


def build_simulation(scenario: Scenario, model: mujoco.MjModel | None = None) -> Simulation:
    """A fresh Simulation for one run of `scenario`, with its own model or `model` (one compiled by
    `build_model_for` for the same vehicle, timestep and integrator: flights may share it)."""
    model = build_model_for(scenario) if model is None else model
    _check_faults(model, scenario)
    context = BuildContext(_believed(model, scenario), 1.0 / scenario.control_rate)
    try:
        stage = "controller"
        controller = plugin("controller", scenario.controller).build(
            options_for("controller", scenario.controller, scenario.controller_options), context)
        stage = "allocation"
        if hasattr(controller, "allocator"):  # an open-loop schedule commands the rotors itself
            allocator = controller.allocator()
        else:
            allocator = plugin("allocation", scenario.allocation).build(
                options_for("allocation", scenario.allocation, scenario.allocation_options), context)
    except OptionError as error:
        raise ScenarioError(f"{scenario.source}: {stage}.{error.key}: {error.reason}") from None
    allocator = _paired_with_px4(scenario, controller, allocator)
    told = scenario.faults.told()
    if told:  # detected faults: the allocation's detector is told them (fdi's), no other can use it
        if not hasattr(allocator, "tell"):
            raise ScenarioError(f"{scenario.source}: faults: detected = true tells the flight controller's detector "
                                f"of the fault, and the {scenario.allocation} allocation has none (fdi and "
                                "fdi_relaxed_hover have one); remove detected or choose one of them")
        allocator.tell(told)
    return Simulation(
        model=model,
        controller=controller,
        allocator=allocator,
        position_reference=scenario.position_reference,
        attitude_reference=scenario.attitude_reference,
        faults=_flown_faults(scenario.faults, model),
        initial=initial_state(scenario, model),
        settings=SimulationSettings(
            duration=scenario.duration,
            control_rate=scenario.control_rate,
            divergence_limit=scenario.divergence_limit,
            seed=scenario.seed,
            disarm_after_landing=scenario.disarm_after_landing,
            floor=scenario.floor,
        ),
        disturbance=scenario.disturbance,
        sensors=scenario.sensors,
        name=scenario.name,
    )
