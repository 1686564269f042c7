"""Scenario files (TOML): what to fly, with which vehicle, controller, allocator and faults.

The schema (every key, unit and default) is the tables below and is documented in scenarios/README.md.
"""

import math
import tomllib
from dataclasses import dataclass, replace
from importlib.resources import files
from pathlib import Path

from hexarotor.controllers.allocation import ALLOCATORS
from hexarotor.controllers.backstepping import BacksteppingGains
from hexarotor.faults import Fault, FaultSchedule
from hexarotor.model import (
    MAX_ARM_LENGTH,
    MAX_DRAG_COEFFICIENT,
    MIN_ARM_LENGTH,
    MIN_INERTIA,
    MIN_MASS,
    VehicleError,
    VehicleOverrides,
)
from hexarotor.references import Reference, Sinusoid, Steps, circle, hover
from hexarotor.schema import Field, ScenarioError, Validator

#: The shipped scenarios (the repository's scenarios/, installed as the package data `hexarotor.scenarios`).
SCENARIOS_DIR = Path(str(files("hexarotor.scenarios")))

VECTOR = Field("vector")
#: Longest flight (s): about 116 simulated days, far beyond any study, short of a run that never ends.
MAX_DURATION = 1e7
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
}
VEHICLE = {
    "tilt_deg": Field("number", default=None, low=0.0, high=90.0, high_open=True, unit="deg"),
    "arm_length": Field("number", default=None, low=MIN_ARM_LENGTH, high=MAX_ARM_LENGTH, unit="m"),
    "mass": Field("number", default=None, low=MIN_MASS, unit="kg"),
    "inertia": Field("vector", default=None, low=MIN_INERTIA, unit="kg m^2"),
    "drag_coefficient": Field("number", default=None, low=0.0, high=MAX_DRAG_COEFFICIENT, unit="m"),
    "max_thrust": Field("number", default=None, low=0.0, low_open=True, unit="N"),
    "thrust_limits": Field("bool", default=None),
    "motor_time_constant": Field("number", default=None, low=0.0, unit="s"),
}
INITIAL = {
    "position": Field("vector", default=(0.0, 0.0, 0.0), unit="m"),
    "velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="m/s"),
    "attitude_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
    "angular_velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="rad/s"),
}
REFERENCE_TYPES = {
    "hover": {"position": Field("vector", default=(0.0, 0.0, 1.0), unit="m")},
    "step": {
        "position": Field("vector", default=(0.0, 0.0, 1.0), unit="m"),
        "times": Field("numbers", default=(), low=0.0, unit="s"),
        "positions": Field("vectors", default=(), unit="m"),
    },
    "circle": {
        "radius": Field("number", default=1.0, low=0.0, low_open=True, unit="m"),
        "period": Field("number", default=10.0, low=0.0, low_open=True, unit="s"),
        "altitude": Field("number", default=1.0, unit="m"),
        "center": Field("vector", default=(0.0, 0.0), length=2, unit="m"),
    },
    "lissajous": {
        "amplitude": Field("vector", default=(1.0, 1.0, 0.0), unit="m"),
        "frequency": Field("vector", default=(0.1, 0.2, 0.0), low=0.0, unit="Hz"),
        "phase_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "offset": Field("vector", default=(0.0, 0.0, 1.0), unit="m"),
    },
}
ATTITUDE_TYPES = {
    "constant": {"value_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg")},
    "lissajous": {
        "amplitude_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "frequency": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, unit="Hz"),
        "phase_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "offset_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
    },
}
GAIN = {"low": 0.0, "low_open": True, "scalar_ok": True}
CONTROLLER = {
    "type": Field("string", default="backstepping", choices=("backstepping",)),
    "k1": Field("vector", default=(2.0,) * 3, **GAIN),
    "k2": Field("vector", default=(8.0,) * 3, **GAIN),
    "k3": Field("vector", default=(6.0,) * 3, **GAIN),
    "k4": Field("vector", default=(0.6,) * 3, **GAIN),
    "attitude_cross_term": Field("string", default="transpose", choices=("transpose", "thesis")),
}
ALLOCATION = {
    "type": Field("string", default="adaptive", choices=ALLOCATORS),
    "gain": Field("number", default=0.1, low=0.0, low_open=True, doc="adaptation gain δ (adaptive only)"),
}
SENSORS = {
    "position_noise_std": Field("number", default=0.0, low=0.0, unit="m"),
    "velocity_noise_std": Field("number", default=0.0, low=0.0, unit="m/s"),
    "attitude_noise_std_deg": Field("number", default=0.0, low=0.0, unit="deg"),
    "angular_velocity_noise_std": Field("number", default=0.0, low=0.0, unit="rad/s"),
}
FAULT = {
    "rotors": Field("rotors"),
    "effectiveness": Field("number_or_numbers", low=0.0, high=1.0),
    "start": Field("number", low=0.0, high=MAX_DURATION, unit="s"),
    "ramp": Field("number", default=0.0, low=0.0, high=MAX_DURATION, unit="s"),
    "end": Field("number", default=math.inf, low=0.0, unit="s", allow_inf=True, doc="inf = never"),
}
SECTIONS = ("simulation", "vehicle", "initial", "reference", "attitude", "controller", "allocation", "sensors")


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
    initial_position: tuple[float, float, float]
    initial_velocity: tuple[float, float, float]
    initial_attitude: tuple[float, float, float]
    initial_angular_velocity: tuple[float, float, float]
    position_reference: Reference
    attitude_reference: Reference
    gains: BacksteppingGains
    thesis_cross_term: bool
    allocation: str
    adaptation_gain: float
    sensor_noise: tuple[float, ...]
    faults: FaultSchedule
    path: Path | None = None
    text: str = ""

    def with_allocation(self, allocation: str) -> "Scenario":
        """The same scenario flown with another allocator."""
        if allocation not in ALLOCATORS:
            raise ScenarioError(f"--allocation: unknown allocation {allocation!r} (allowed: {', '.join(ALLOCATORS)})")
        return replace(self, allocation=allocation)

    def with_duration(self, duration: float) -> "Scenario":
        """The same scenario with another duration (s), at least one control period."""
        if not (math.isfinite(duration) and 0.0 < duration <= MAX_DURATION):
            raise ScenarioError(f"--duration: must be a number of seconds in (0, {MAX_DURATION:g}], got {duration!r}")
        problem = _too_short(duration, self.control_rate)
        if problem:
            raise ScenarioError(f"--duration: {problem}")
        return replace(self, duration=duration)

    @property
    def source(self) -> str:
        """Where the scenario came from, for messages: its file, or its name."""
        return str(self.path) if self.path is not None else self.name


def _too_short(duration: float, control_rate: float) -> str | None:
    """Why a flight of `duration` s at `control_rate` Hz would have no control step, or None."""
    if duration * control_rate + 1e-9 >= 1.0:
        return None
    return (f"{duration:g} s is shorter than one control period ({1.0 / control_rate:g} s at {control_rate:g} Hz): "
            "the flight would have no control step")


def _radians(values: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


def _typed_section(check: Validator, table: dict, key: str, types: dict, default_type: str | None) -> tuple:
    section = check.table(table, key)
    kind_field = Field("string", default=default_type or None, choices=tuple(types))
    if "type" not in section and default_type is None:
        check.fail(f"{key}.type", f"missing; must be {kind_field.describe()}")
    kind = check.value(section.get("type", default_type), f"{key}.type", kind_field)
    body = {k: v for k, v in section.items() if k != "type"}
    return kind, check.section(body, f"{key}.", types[kind])


def _position_reference(check: Validator, table: dict) -> Reference:
    kind, v = _typed_section(check, table, "reference", REFERENCE_TYPES, None)
    if kind == "hover":
        return hover(v["position"])
    if kind == "step":
        if len(v["times"]) != len(v["positions"]):
            check.fail("reference.positions", f"needs one position per time ({len(v['times'])} times)")
        if any(b <= a for a, b in zip(v["times"], v["times"][1:], strict=False)):
            check.fail("reference.times", "must increase strictly")
        return Steps(v["position"], v["times"], v["positions"])
    if kind == "circle":
        return circle(v["radius"], v["period"], v["altitude"], v["center"])
    return Sinusoid(v["amplitude"], v["frequency"], _radians(v["phase_deg"]), v["offset"])


def _attitude_reference(check: Validator, table: dict) -> Reference:
    kind, v = _typed_section(check, table, "attitude", ATTITUDE_TYPES, "constant")
    if kind == "constant":
        return hover(_radians(v["value_deg"]))
    return Sinusoid(
        _radians(v["amplitude_deg"]), v["frequency"], _radians(v["phase_deg"]), _radians(v["offset_deg"])
    )


def _faults(check: Validator, entries: object) -> FaultSchedule:
    if entries is None:
        return FaultSchedule()
    if not isinstance(entries, list):
        check.fail("faults", "must be an array of tables ([[faults]])")
    faults = []
    for n, entry in enumerate(entries, start=1):
        key = f"faults[{n}]"
        if not isinstance(entry, dict):
            check.fail(key, f"must be a table (a [[faults]] entry), got {type(entry).__name__}")
        v = check.section(entry, f"{key}.", FAULT)
        rotors, effectiveness = v["rotors"], v["effectiveness"]
        if isinstance(effectiveness, tuple):
            if len(effectiveness) != len(rotors):
                check.fail(f"{key}.effectiveness", f"needs one value per rotor ({len(rotors)}) or a single value")
        else:
            effectiveness = (effectiveness,) * len(rotors)
        if not v["end"] > v["start"] + v["ramp"]:
            check.fail(f"{key}.end", f"must be after start + ramp ({v['start'] + v['ramp']:g} s)")
        faults.append(Fault(rotors, effectiveness, v["start"], v["ramp"], v["end"]))
    return FaultSchedule.of(faults)


def parse_scenario(
    text: str, where: str, default_name: str = "scenario", duration: float | None = None
) -> Scenario:
    """Validate scenario TOML `text`; `where` names it in error messages. `duration` (s), when given, replaces
    the file's (which may then be missing), as `--duration` does."""
    check = Validator(where)
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark, as some editors write
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: not valid TOML: {error}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not a scenario: arrays or tables nested too deeply") from None
    top = {k: v for k, v in document.items() if k not in (*SECTIONS, "faults")}
    top_fields = TOP if duration is None else {**TOP, "duration": replace(TOP["duration"], default=duration)}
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
    try:
        vehicle = VehicleOverrides(**veh)
    except VehicleError as error:
        check.fail(f"vehicle.{error.key}" if error.key else "vehicle", error.reason)
    init = check.section(check.table(document.get("initial"), "initial"), "initial.", INITIAL)
    ctrl = check.section(check.table(document.get("controller"), "controller"), "controller.", CONTROLLER)
    alloc = check.section(check.table(document.get("allocation"), "allocation"), "allocation.", ALLOCATION)
    sensors = check.section(check.table(document.get("sensors"), "sensors"), "sensors.", SENSORS)
    if "reference" not in document:
        check.fail("reference", "missing; a [reference] table with a type is required")
    noise = (
        (sensors["position_noise_std"],) * 3
        + (sensors["velocity_noise_std"],) * 3
        + (math.radians(sensors["attitude_noise_std_deg"]),) * 3
        + (sensors["angular_velocity_noise_std"],) * 3
    )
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
        initial_position=init["position"],
        initial_velocity=init["velocity"],
        initial_attitude=_radians(init["attitude_deg"]),
        initial_angular_velocity=init["angular_velocity"],
        position_reference=_position_reference(check, document["reference"]),
        attitude_reference=_attitude_reference(check, document.get("attitude")),
        gains=BacksteppingGains(ctrl["k1"], ctrl["k2"], ctrl["k3"], ctrl["k4"]),
        thesis_cross_term=ctrl["attitude_cross_term"] == "thesis",
        allocation=alloc["type"],
        adaptation_gain=alloc["gain"],
        sensor_noise=noise,
        faults=_faults(check, document.get("faults")),
        text=text,
    )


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


def load_scenario(name_or_path: str, duration: float | None = None) -> Scenario:
    """Read and validate a scenario from a path or a shipped name; `duration` (s) replaces the file's."""
    path = resolve(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read: {error}") from None
    return replace(parse_scenario(text, str(path), path.stem, duration), path=path)
