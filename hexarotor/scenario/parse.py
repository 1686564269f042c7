"""Scenario files (TOML): what to fly, with which vehicle, controller, allocator and faults.

The schema (every key, unit and default) is the tables below and is documented in scenarios/README.md.
"""

import math
from dataclasses import dataclass, field, replace
from importlib.resources import files
from pathlib import Path

from hexarotor.control.references import Reference
from hexarotor.controllers.allocation.base import FLAT_AXES, actuated_axes
from hexarotor.engine.simulation import control_steps, last_control_time
from hexarotor.faults.schedule import FaultSchedule
from hexarotor.physics.disturbances import Disturbance, NoDisturbance
from hexarotor.physics.sensors import SensorModel
from hexarotor.plugins.registry import STAGES, OptionError, options_fields, plugins
from hexarotor.scenario.schema import MAX_DURATION, Field, ScenarioError, Validator, read_toml
from hexarotor.scenario.sensing import onboard, with_sensor_faults
from hexarotor.sensing.faults import SensorFault
from hexarotor.vehicle.airframe import DEFAULT_AIRFRAME, Airframe, load_airframe, vehicle_option
from hexarotor.vehicle.effectiveness import effectiveness_matrix
from hexarotor.vehicle.model import (
    MAX_ARM_LENGTH,
    MAX_DRAG_COEFFICIENT,
    MIN_ARM_LENGTH,
    MIN_INERTIA,
    MIN_MASS,
    VehicleError,
    VehicleOverrides,
    apply_overrides,
)
from hexarotor.vehicle.model_error import ModelError

#: The shipped scenarios (the repository's scenarios/, installed as the package data `hexarotor.scenarios`).
SCENARIOS_DIR = Path(str(files("hexarotor.scenarios")))

VECTOR = Field("vector")
#: Most physics steps per control step.
MAX_SUBSTEPS = 100_000

TOP = {
    "name": Field("string", default=None, doc="defaults to the file name"),
    "description": Field("string", default=""),
    "duration": Field("number", low=0.0, high=MAX_DURATION, low_open=True, unit="s"),
}
SIMULATION = {
    "timestep": Field("number", default=0.001, low=1e-6, high=0.1, unit="s"),
    "control_rate": Field("number", default=1000.0, low=0.0, low_open=True, unit="Hz"),
    "seed": Field("integer", default=0, low=0, high=2**63 - 1),
    "integrator": Field("string", default="RK4", choices=("RK4", "Euler", "implicitfast")),
    "divergence_limit": Field("number", default=50.0, low=0.0, low_open=True, unit="m"),
    "floor": Field("bool", default=True,
                   doc="false: no floor (the vehicle flies through z = 0, as in the thesis, which had none)"),
    "disarm_after_landing": Field("number", default=math.inf, low=0.0, allow_inf=True, unit="s",
                                  doc="cut the motors this long after the vehicle has landed on its gear (PX4's "
                                      "COM_DISARM_LAND; inf: never)"),
}
VEHICLE = {
    "airframe": Field("string", default=DEFAULT_AIRFRAME,
                      doc="a shipped airframe (`hexarotor list`) or an airframe file, relative to the scenario file; "
                          "the keys below override its table"),
    "tilt_deg": Field("number", default=None, low=0.0, high=90.0, high_open=True, unit="deg"),
    "arm_length": Field("number", default=None, low=MIN_ARM_LENGTH, high=MAX_ARM_LENGTH, unit="m"),
    "mass": Field("number", default=None, low=MIN_MASS, unit="kg"),
    "inertia": Field("vector", default=None, low=MIN_INERTIA, unit="kg m^2"),
    "drag_coefficient": Field("number", default=None, low=0.0, high=MAX_DRAG_COEFFICIENT, unit="m"),
    "max_thrust": Field("number", default=None, low=0.0, low_open=True, unit="N"),
    "thrust_limits": Field("bool", default=None),
    "motor_time_constant": Field("number", default=None, low=0.0, unit="s"),
}
MODEL_ERROR = {
    "mass_scale": Field("number", default=1.0, low=0.0, low_open=True, doc="believed / true mass"),
    "inertia_scale": Field("number", default=1.0, low=0.0, low_open=True, doc="believed / true inertia"),
    "tilt_error_deg": Field("number", default=0.0, low=-45.0, high=45.0, unit="deg", doc="believed − true tilt"),
    "arm_length_error": Field("number", default=0.0, low=-0.2, high=1.0, unit="m", doc="believed − true arm length"),
    "center_of_mass_offset": Field("vector", default=(0.0, 0.0, 0.0), low=-0.5, high=0.5, unit="m",
                                   doc="the believed centre of mass, body frame, from the true one"),
}
INITIAL = {
    "position": Field("vector", default=(0.0, 0.0, 0.0), unit="m"),
    "velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="m/s"),
    "attitude_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
    "angular_velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="rad/s"),
    "on_ground": Field("bool", default=False,
                       doc="start standing on the landing gear, at rest, motors at idle (position: x, y only)"),
}
SECTIONS = ("simulation", "vehicle", "model_error", "initial", "reference", "attitude", "controller", "allocation",
            "sensors", "estimator", "disturbance")
#: The default plug-in of each stage whose table may be left out (a [reference] table is required).
DEFAULT_TYPES = {"controller": "backstepping", "allocation": "adaptive", "attitude": "constant",
                 "disturbance": "none", "sensors": "gaussian", "fault": "loss_of_effectiveness"}
#: Stages whose table may hold the keys of all their plug-ins (so `compare` flies each allocator with its own).
SHARED_OPTIONS = ("controller", "allocation")
#: The controller that commands the rotors itself (a schedule of thrusts or speeds): it takes no allocation.
OPEN_LOOP = "open_loop"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI units, radians). `text` is the file's source, `path` where it came from."""

    name: str
    description: str
    duration: float
    timestep: float
    control_rate: float
    seed: int
    integrator: str
    divergence_limit: float
    vehicle: VehicleOverrides
    airframe: Airframe
    initial_position: tuple[float, float, float]
    initial_velocity: tuple[float, float, float]
    initial_attitude: tuple[float, float, float]
    initial_angular_velocity: tuple[float, float, float]
    position_reference: Reference
    attitude_reference: Reference
    controller: str
    controller_options: dict
    allocation: str
    allocation_options: dict
    sensors: SensorModel
    faults: FaultSchedule
    disturbance: Disturbance = field(default_factory=NoDisturbance)
    model_error: ModelError = field(default_factory=ModelError)
    path: Path | None = None
    text: str = ""
    on_ground: bool = False
    disarm_after_landing: float = math.inf
    floor: bool = True

    def with_allocation(self, allocation: str) -> "Scenario":
        """The same scenario flown with another allocator (with the [allocation] keys the file gave for it)."""
        allowed = plugins("allocation")
        if allocation not in allowed:
            raise ScenarioError(f"--allocation: unknown allocation {allocation!r} (allowed: {', '.join(allowed)})")
        if self.controller == OPEN_LOOP:
            raise ScenarioError(f"--allocation: {self.source}'s controller is open_loop, which commands the rotors "
                                "itself: it takes no allocation (fly it with `run`, without --allocation)")
        return replace(self, allocation=allocation)

    def with_controller(self, controller: str) -> "Scenario":
        """The same scenario flown with another controller (with the [controller] keys the file gave for it)."""
        allowed = plugins("controller")
        if controller not in allowed:
            raise ScenarioError(f"--controller: unknown controller {controller!r} (allowed: {', '.join(allowed)})")
        return replace(self, controller=controller)

    def with_duration(self, duration: float) -> "Scenario":
        """The same scenario with another duration (s), at least one control period."""
        if not (math.isfinite(duration) and 0.0 < duration <= MAX_DURATION):
            raise ScenarioError(f"--duration: must be a number of seconds in (0, {MAX_DURATION:g}], got {duration!r}")
        problem = _too_short(duration, self.control_rate)
        if problem:
            raise ScenarioError(f"--duration: {problem}")
        return replace(self, duration=duration)

    @property
    def rotor_count(self) -> int:
        """N, the rotors of the scenario's airframe."""
        return self.airframe.rotor_count

    @property
    def flown_allocation(self) -> str:
        """What allocates the rotors' thrusts in flight: the allocation's type, or `open_loop` for an open-loop
        controller, which commands the rotors itself (the file's [allocation], if any, is not flown)."""
        return OPEN_LOOP if self.controller == OPEN_LOOP else self.allocation

    @property
    def source(self) -> str:
        """Where the scenario came from, for messages: its file, or its name."""
        return str(self.path) if self.path is not None else self.name


def _too_short(duration: float, control_rate: float) -> str | None:
    """Why a flight of `duration` s at `control_rate` Hz would have no control step, or None."""
    if control_steps(duration, control_rate) >= 1:
        return None
    return (f"{duration:g} s is shorter than one control period ({1.0 / control_rate:g} s at {control_rate:g} Hz): "
            "the flight would have no control step")


def _radians(values: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


#: The controller a flat airframe flies when the scenario names none (the others: DEFAULT_TYPES).
FLAT_CONTROLLER = "geometric_cascade"


def _flat(airframe: Airframe, overrides: VehicleOverrides) -> bool:
    """Whether the airframe, with the scenario's overrides, is flat (B acts on Fz, Mx, My, Mz only)."""
    try:
        flown = apply_overrides(airframe, overrides)
    except VehicleError:
        return False  # reported where the model is built
    return actuated_axes(effectiveness_matrix(flown)) == FLAT_AXES


def _plugin_table(check: Validator, document: dict, stage: str, default: str | None = None) -> tuple[str, dict]:
    """The plug-in a stage's table selects with `type` (default: `default`, else the stage's) and its validated
    keys. A table of a SHARED_OPTIONS stage may hold the keys of every plug-in of the stage; the others only those
    of the selected one."""
    table = STAGES[stage]
    section = check.table(document.get(table), table)
    default = default or DEFAULT_TYPES.get(stage)
    choices = tuple(plugins(stage))
    kind_field = Field("string", default=default, choices=choices)
    if "type" not in section and default is None:
        check.fail(f"{table}.type", f"missing; must be {kind_field.describe()}")
    kind = check.value(section.get("type", default), f"{table}.type", kind_field)
    fields = options_fields(stage) if stage in SHARED_OPTIONS else dict(plugins(stage)[kind].fields)
    body = {k: v for k, v in section.items() if k != "type"}
    return kind, check.section(body, f"{table}.", fields, also_allowed=("type",))


def _built(check: Validator, stage: str, kind: str, values: dict) -> object:
    """The plug-in object of a stage that needs no vehicle (references, disturbances)."""
    try:
        return plugins(stage)[kind].build(values, None)
    except OptionError as error:
        check.fail(f"{STAGES[stage]}.{error.key}", error.reason)


def _faults(check: Validator, entries: object, last_step: float | None) -> tuple[FaultSchedule, tuple]:
    """The [[faults]] entries, each built by the fault model its `type` selects; each must start by the flight's
    `last_step` (s, the last control step of the file's own duration; None when --duration replaces it: a
    shortened look at a scenario may end before its fault). Returns the rotor faults' schedule and the sensor
    faults (hexarotor.sensing.faults, each with its entry's key), apart."""
    if entries is None:
        return FaultSchedule((), check.rotor_count), ()
    if not isinstance(entries, list):
        check.fail("faults", "must be an array of tables ([[faults]])")
    faults, sensor_faults = [], []
    registered = plugins("fault")
    kind_field = Field("string", default=DEFAULT_TYPES["fault"], choices=tuple(registered))
    for n, entry in enumerate(entries, start=1):
        key = f"faults[{n}]"
        if not isinstance(entry, dict):
            check.fail(key, f"must be a table (a [[faults]] entry), got {type(entry).__name__}")
        kind = check.value(entry.get("type", DEFAULT_TYPES["fault"]), f"{key}.type", kind_field)
        values = check.section({k: v for k, v in entry.items() if k != "type"}, f"{key}.",
                               dict(registered[kind].fields), also_allowed=("type",))
        try:
            built = registered[kind].build(values, None)
        except OptionError as error:
            check.fail(f"{key}.{error.key}", error.reason)
        if isinstance(built, SensorFault):
            sensor_faults.append((key, built))
        else:
            faults.append(built)
        if last_step is not None and built.start > last_step + 1e-9:
            check.fail(f"{key}.start", f"{built.start!r} s is after the flight's last control step "
                                       f"({last_step:.9g} s; duration, simulation.control_rate)")
    try:
        return FaultSchedule.of(faults, check.rotor_count), tuple(sensor_faults)
    except ValueError as error:
        check.fail("faults", str(error))


def _airframe(check: Validator, name_or_path: str, folder: Path | None) -> Airframe:
    """The scenario's airframe (a path relative to `folder`, or to the working folder without one), or the
    one-line error naming vehicle.airframe (or the airframe file's own key)."""
    try:
        return load_airframe(name_or_path, folder)
    except ScenarioError as error:
        message = str(error)
        if "no such airframe" in message:
            check.fail("vehicle.airframe", message)
        raise


def parse_scenario(
    text: str, where: str, default_name: str = "scenario", duration: float | None = None,
    folder: Path | None = None, airframe: Airframe | None = None,
) -> Scenario:
    """Validate scenario TOML `text`; `where` names it in error messages. `duration` (s), when given, replaces
    the file's (which may then be missing), as `--duration` does. `folder`: where an airframe path is relative to
    (the scenario file's folder; default the working folder). `airframe`, when given, replaces the file's (as
    `--vehicle` does)."""
    check = Validator(where)
    text = text.removeprefix("\ufeff")
    document = read_toml(text, where, "scenario")
    top = {k: v for k, v in document.items() if k not in (*SECTIONS, "faults")}
    top_fields = TOP if duration is None else {**TOP, "duration": replace(TOP["duration"], default=duration)}
    if duration is None and "duration" not in top:
        check.fail("duration", f"missing; must be {TOP['duration'].describe()} (s), in the file or as --duration")
    v = check.section(top, "", top_fields, tables=(*SECTIONS, "[faults]"))
    if duration is not None:
        v["duration"] = check.value(duration, "--duration", TOP["duration"])
    sim = check.section(check.table(document.get("simulation"), "simulation"), "simulation.", SIMULATION)
    physics_rate = 1.0 / sim["timestep"]
    substeps = physics_rate / sim["control_rate"]
    if abs(substeps - round(substeps)) > 1e-6 or round(substeps) < 1:
        check.fail(
            "simulation.control_rate",
            f"{sim['control_rate']:g} Hz must divide the physics rate 1/timestep = {physics_rate:g} Hz",
        )
    if substeps > MAX_SUBSTEPS:
        check.fail("simulation.control_rate", f"{sim['control_rate']:g} Hz is {substeps:.3g} physics steps per "
                   f"control step at timestep {sim['timestep']:g} s; at most {MAX_SUBSTEPS} are allowed")
    too_short = _too_short(v["duration"], sim["control_rate"])
    if too_short:
        check.fail("duration" if duration is None else "--duration", too_short)
    veh = check.section(check.table(document.get("vehicle"), "vehicle"), "vehicle.", VEHICLE)
    named = veh.pop("airframe")
    airframe = _airframe(check, named, folder) if airframe is None else airframe
    check.rotor_count = airframe.rotor_count
    try:
        vehicle = VehicleOverrides(**veh)
    except VehicleError as error:
        check.fail(f"vehicle.{error.key}" if error.key else "vehicle", error.reason)
    errors = check.section(check.table(document.get("model_error"), "model_error"), "model_error.", MODEL_ERROR)
    model_error = ModelError(**errors)
    init = check.section(check.table(document.get("initial"), "initial"), "initial.", INITIAL)
    if init["on_ground"]:
        if not sim["floor"]:
            check.fail("initial.on_ground", "the scenario has no floor to stand on (simulation.floor = false)")
        _check_on_ground(check, init, airframe)
    controller, controller_options = _plugin_table(check, document, "controller",
                                                   FLAT_CONTROLLER if _flat(airframe, vehicle) else None)
    allocation, allocation_options = _plugin_table(check, document, "allocation")
    if controller == "px4" and folder is not None and controller_options.get("parameters"):
        # PX4's parameter file, like the airframe, is relative to the scenario file's folder
        given = Path(controller_options["parameters"]).expanduser()
        if not given.is_absolute():
            controller_options = {**controller_options, "parameters": str(folder / given)}
    if controller == OPEN_LOOP and duration is None:  # (a shortened look, --duration, may end before its rows)
        last = last_control_time(v["duration"], sim["control_rate"])
        late = [t for t in controller_options.get("times", ()) if t > last + 1e-9]
        if late:
            check.fail("controller.times", f"{len(late)} row(s) from {late[0]!r} s on start after the flight's last "
                                           f"control step ({last:.9g} s; duration, simulation.control_rate): they "
                                           "would never be flown")
    if controller == OPEN_LOOP and "allocation" in document:
        check.fail("allocation", 'an open-loop controller commands the rotors itself: remove [allocation] (or the '
                                 'controller\'s type = "open_loop")')
    if "reference" not in document:
        check.fail("reference", "missing; a [reference] table with a type is required")
    position_reference = _built(check, "reference", *_plugin_table(check, document, "reference"))
    if hasattr(position_reference, "for_standing_height"):  # a landing ends standing on the gear (the land type)
        position_reference = _landing(check, position_reference, airframe, vehicle, sim["floor"])
    attitude_reference = _built(check, "attitude", *_plugin_table(check, document, "attitude"))
    disturbance = _built(check, "disturbance", *_plugin_table(check, document, "disturbance"))
    if hasattr(disturbance, "for_airframe"):  # one body drag: the airframe's where it has one (the wind's)
        try:
            disturbance = disturbance.for_airframe(airframe)
        except OptionError as error:
            check.fail(f"disturbance.{error.key}", error.reason)
    sensor_kind, sensor_values = _plugin_table(check, document, "sensors")
    sensors = onboard(check, sensor_kind, sensor_values, document.get("estimator"), sim["control_rate"],
                      v["duration"], airframe, vehicle.mass)
    if sensors is None:
        sensors = _built(check, "sensors", sensor_kind, sensor_values)
    faults, sensor_faults = _faults(check, document.get("faults"),
                                    last_control_time(v["duration"], sim["control_rate"]) if duration is None else None)
    if sensor_faults:
        sensors = with_sensor_faults(check, sensors, sensor_faults)
    return Scenario(
        name=v["name"] or default_name,
        description=v["description"],
        duration=v["duration"],
        timestep=sim["timestep"],
        control_rate=sim["control_rate"],
        seed=sim["seed"],
        integrator=sim["integrator"],
        divergence_limit=sim["divergence_limit"],
        vehicle=vehicle,
        airframe=airframe,
        initial_position=init["position"],
        initial_velocity=init["velocity"],
        initial_attitude=_radians(init["attitude_deg"]),
        initial_angular_velocity=init["angular_velocity"],
        position_reference=position_reference,
        attitude_reference=attitude_reference,
        controller=controller,
        controller_options=controller_options,
        allocation=allocation,
        allocation_options=allocation_options,
        sensors=sensors,
        faults=faults,
        disturbance=disturbance,
        model_error=model_error,
        text=text,
        on_ground=init["on_ground"],
        disarm_after_landing=sim["disarm_after_landing"],
        floor=sim["floor"],
    )


def _landing(check: Validator, reference: Reference, airframe: Airframe, vehicle: VehicleOverrides,
             floor: bool) -> Reference:
    """A descent whose height the scenario leaves out, ending where the flown vehicle stands on its gear (0 m
    without a floor or a gear)."""
    try:
        gear = apply_overrides(airframe, vehicle).gear() if floor else None
    except VehicleError:
        return reference  # the vehicle's own error is reported where it is built
    landing = reference.for_standing_height(gear.standing_height() if gear is not None else 0.0)
    if not landing.height < landing.position[2]:
        check.fail("reference.position", f"z = {landing.position[2]!r} m is not above where the descent ends "
                                         f"({landing.height:.4g} m, the vehicle standing on its gear): a landing "
                                         "descends")
    return landing


def _check_on_ground(check: Validator, init: dict, airframe: Airframe) -> None:
    """What `[initial] on_ground = true` cannot go with: a height, a motion, a tilt, a vehicle without gear."""
    if airframe.landing_gear.feet is not None and len(airframe.landing_gear.feet) == 0:
        table = f"the airframe {airframe.source}" if airframe.source else f"airframe {airframe.name!r}"
        check.fail("initial.on_ground", f"{table} has no landing gear (its landing_gear.feet = []): it has nothing "
                                        "to stand on")
    z = init["position"][2]
    if z != 0.0:
        where = "above" if z > 0.0 else "below"
        check.fail("initial.position", f"z = {z:g} m is {where} the floor; with on_ground = true the vehicle stands "
                                       "on its gear on the floor (give x and y, and z = 0 or none)")
    for key, unit in (("velocity", "m/s"), ("angular_velocity", "rad/s")):
        if any(init[key]):
            check.fail(f"initial.{key}", f"must be zero with on_ground = true (the vehicle stands still), got "
                                         f"{list(init[key])} {unit}")
    roll, pitch, _ = init["attitude_deg"]
    if roll != 0.0 or pitch != 0.0:
        check.fail("initial.attitude_deg", f"roll and pitch must be 0 with on_ground = true (the vehicle stands level "
                                           f"on its gear; yaw is free), got {list(init['attitude_deg'])} deg")


def shipped_scenarios() -> dict[str, Path]:
    """Name → path of the scenarios in scenarios/."""
    return {p.stem: p for p in sorted(SCENARIOS_DIR.glob("*.toml"))}


def resolve(name_or_path: str) -> Path:
    """A scenario file from a path or a shipped scenario's name. A bare name of a shipped scenario (no folder, no
    suffix) means the shipped one, even if a file of that name is in the working folder: write ./NAME for that."""
    shipped = shipped_scenarios()
    if name_or_path in shipped:
        return shipped[name_or_path]
    path = Path(name_or_path)
    shown = repr(name_or_path)[1:-1]
    try:
        if path.is_file():
            return path
        exists = path.exists()
    except OSError as error:  # e.g. a name longer than the file system allows
        raise ScenarioError(f"{shown[:80]}: cannot read: {error.strerror or error}") from None
    if exists:
        raise ScenarioError(f"{shown}: not a regular file (a folder or a device); give a scenario file")
    if path.suffix == ".toml" or "/" in name_or_path:
        raise ScenarioError(f"{shown}: no such file")
    raise ScenarioError(f"{shown}: no such scenario file or shipped scenario (shipped: {', '.join(shipped)})")


def load_scenario(name_or_path: str, duration: float | None = None, vehicle: str | None = None) -> Scenario:
    """Read and validate a scenario from a path or a shipped name; `duration` (s) replaces the file's, `vehicle`
    (a shipped airframe's name or an airframe file, relative to the working folder) the file's airframe."""
    path = resolve(name_or_path)
    airframe = None if vehicle is None else vehicle_option(vehicle)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read: {error}") from None
    return replace(parse_scenario(text, str(path), path.stem, duration, folder=path.parent, airframe=airframe),
                   path=path)
