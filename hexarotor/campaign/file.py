"""Campaign files (TOML): a base scenario, the allocations to compare, a fault distribution, optional sweep axes,
the number of runs and a seed. Validated as strictly as scenarios, with the same one-line errors; the schema is
documented in scenarios/campaigns/README.md.

Run i of a campaign is a pure function of (file, seed, i): its sample s = i // cells draws the faults and the
sensor seed from a generator seeded with (seed, s), and its sweep cell i % cells sets the swept keys. Every
allocation flies the same run (a paired design).
"""

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hexarotor.campaign.inputs import Input, airframe_reference, pin_airframe, text_input
from hexarotor.plugins.registry import plugins
from hexarotor.scenario.parse import VEHICLE, parse_scenario, resolve
from hexarotor.scenario.schema import MAX_DURATION, MAX_INTEGER, Field, ScenarioError, Validator, read_toml
from hexarotor.vehicle.airframe import (
    DEFAULT_AIRFRAME,
    MAX_ROTORS,
    Airframe,
    resolve_airframe,
    shipped_airframes,
)

#: Allocations flown when a campaign names none.
DEFAULT_ALLOCATIONS = ("nominal", "adaptive")
#: Most runs of one campaign (samples × sweep cells).
MAX_RUNS = 10_000_000

TOP = {
    "name": Field("string", default=None, doc="defaults to the file name"),
    "description": Field("string", default=""),
    "base": Field("string", doc="a shipped scenario's name, or a path relative to the campaign file"),
    "runs": Field("integer", low=1, high=MAX_RUNS, doc="fault samples (each flown in every sweep cell)"),
    "seed": Field("integer", default=0, low=0, high=MAX_INTEGER),
    "duration": Field("number", default=None, low=0.0, low_open=True, high=MAX_DURATION, unit="s",
                      doc="replaces the base scenario's"),
    "shard_size": Field("integer", default=16, low=1, high=100_000, doc="runs per shard (the unit of resume)"),
    "log": Field("numbers", default=(), low=0.0, doc="runs whose every control step is written as a Parquet time "
                 "series (docs/timeseries.md) into the campaign folder's logs/, one file per run and allocation"),
}
#: Most runs a campaign's `log` may list (each writes about 0.3 MB per simulated minute and allocation).
MAX_LOGGED_RUNS = 1000
FAULTS = {
    "count": Field("integers", default=1, doc="rotors that fail: one count, or a list to choose from uniformly"),
    "rotors": Field("rotor_sets", default="uniform",
                    doc='"uniform" (distinct rotors chosen uniformly) or a list of rotor lists to choose from'),
    "effectiveness": Field("distribution", default=[0.0, 1.0], low=0.0, high=1.0, doc="Λ of each failed rotor"),
    "start": Field("distribution", default=5.0, low=0.0, high=MAX_DURATION, unit="s",
                   doc="when the fault begins; its largest value must be before the flights end"),
    "ramp": Field("distribution", default=0.0, low=0.0, high=MAX_DURATION, unit="s", doc="0 = abrupt"),
    "duration": Field("distribution", default=math.inf, low=0.0, low_open=True, unit="s",
                      doc="how long the fault lasts before the rotor recovers (intermittent); inf = for good"),
    "total_loss_probability": Field("number", default=0.0, low=0.0, high=1.0,
                                    doc="chance that a failed rotor is lost outright (Λ = 0)"),
    "kind": Field("strings", default="loss_of_effectiveness",
                  doc="what fails, one kind or a list to choose from uniformly: " + ", ".join(
                      '"' + k + '"' for k in ("loss_of_effectiveness", "propeller_damage", "propeller_lost",
                                              "motor_off", "stuck", "sluggish", "delayed")) +
                      " (propeller_damage: thrust × the effectiveness draw, torque × torque_factor; stuck: the "
                      "motor frozen where it is)"),
    "torque_factor": Field("distribution", default=[0.0, 1.0], low=0.0, high=2.0,
                           doc="kind propeller_damage: the drag torque's factor"),
    "time_constant_factor": Field("distribution", default=[1.0, 5.0], low=0.0, low_open=True, high=1e3,
                                  doc="kind sluggish: the motors' time constants × this"),
    "delay_steps": Field("distribution", default=[1.0, 20.0], low=1.0, high=1000.0,
                         doc="kind delayed: the commands' delay in control steps (rounded to a whole number)"),
}
#: The fault kinds a campaign samples and the scenario fault type each becomes.
FAULT_KINDS = ("loss_of_effectiveness", "propeller_damage", "propeller_lost", "motor_off", "stuck", "sluggish",
               "delayed")
SWEEP = {
    "key": Field("string", doc='a scenario key, "table.key" (e.g. "allocation.gain") or a top-level key'),
    "values": Field("values", doc="the values it takes, each crossed with every other axis and every sample"),
}


@dataclass(frozen=True)
class Distribution:
    """A number drawn per run: `fixed` (value), `uniform` in [low, high], or `choice` among values."""

    kind: str
    values: tuple[float, ...]

    def sample(self, rng: np.random.Generator) -> float:
        """One draw (always consumes exactly one uniform number, so later draws do not depend on the kind)."""
        u = rng.random()
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "uniform":
            low, high = self.values
            return low + (high - low) * u
        return self.values[min(int(u * len(self.values)), len(self.values) - 1)]

    @property
    def low(self) -> float:
        """The smallest value it can take."""
        return min(self.values)

    @property
    def high(self) -> float:
        """The largest value it can take."""
        return max(self.values)


@dataclass(frozen=True)
class FaultDistribution:
    """What fails in one run: how many rotors, which, how much, when, for how long."""

    count: tuple[int, ...]
    rotor_sets: tuple[tuple[int, ...], ...] | None  # None: distinct rotors chosen uniformly
    effectiveness: Distribution
    start: Distribution
    ramp: Distribution
    duration: Distribution
    total_loss_probability: float
    kinds: tuple[str, ...] = ("loss_of_effectiveness",)
    torque_factor: Distribution | None = None
    time_constant_factor: Distribution | None = None
    delay_steps: Distribution | None = None

    @property
    def only_loss_of_effectiveness(self) -> bool:
        """True for the distribution campaigns had before fault kinds (its runs draw nothing more)."""
        return self.kinds == ("loss_of_effectiveness",)


@dataclass(frozen=True)
class SweepAxis:
    """One swept scenario key ("table.key" or a top-level key) and its values."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Campaign:
    """A validated campaign. `base_text` is the base scenario's TOML, `text` the campaign file's."""

    name: str
    description: str
    path: Path | None
    text: str
    base: str
    base_path: Path
    base_text: str
    allocations: tuple[str, ...]
    runs: int
    seed: int
    duration: float | None
    shard_size: int
    faults: FaultDistribution
    sweep: tuple[SweepAxis, ...]
    #: The airframe every run flies instead of the base scenario's (`--vehicle`; a shipped name or an absolute
    #: path), and the campaign file's folder (a swept airframe file is relative to it).
    vehicle: str | None = None
    folder: Path | None = None
    #: Runs whose time series are written (`log`), and where (the campaign folder's logs/, set when it flies).
    log_runs: tuple[int, ...] = ()
    log_folder: Path | None = None
    #: Every file its flights read, pinned (hexarotor.campaign.inputs): the campaign file, the base scenario, each
    #: airframe flown; and those airframes as read then (a run's airframe reference → Airframe), which the runs fly.
    inputs: tuple[Input, ...] = ()
    airframes: tuple[tuple[str, Airframe], ...] = ()

    def airframe(self, reference: str) -> Airframe | None:
        """The airframe pinned for a run's vehicle.airframe (airframe_reference), or None if none is."""
        return next((airframe for name, airframe in self.airframes if name == reference), None)

    @property
    def cells(self) -> tuple[tuple[Any, ...], ...]:
        """Every combination of sweep values (one empty cell without sweeps), in a fixed order."""
        return tuple(itertools.product(*(axis.values for axis in self.sweep)))

    @property
    def total_runs(self) -> int:
        """Samples × sweep cells."""
        return self.runs * len(self.cells)

    @property
    def source(self) -> str:
        """Where the campaign came from, for messages."""
        return str(self.path) if self.path is not None else self.name

    def with_runs(self, runs: int) -> "Campaign":
        """The same campaign with another number of samples (runs are the same: run i does not depend on it)."""
        from dataclasses import replace

        if not 1 <= runs <= MAX_RUNS:
            raise ScenarioError(f"--runs: must be an integer in [1, {MAX_RUNS}], got {runs}")
        beyond = [r for r in self.log_runs if r >= runs * len(self.cells)]
        if beyond:
            raise ScenarioError(f"--runs: {runs} samples leave runs 0 to {runs * len(self.cells) - 1}, but "
                                f"{self.source}'s log lists run {beyond[0]}: give more runs or shorten log")
        return replace(self, runs=runs)


def _distribution(check: Validator, value: Any, key: str, spec: Field) -> Distribution:
    number = Field("number", low=spec.low, high=spec.high, low_open=spec.low_open, unit=spec.unit,
                   allow_inf=spec.default == math.inf)
    allowed = "a number (fixed), [low, high] (uniform) or {choice = [values]}"
    if isinstance(value, int | float) and not isinstance(value, bool):
        return Distribution("fixed", (check.value(value, key, number),))
    if isinstance(value, list):
        if len(value) != 2:
            check.fail(key, f"must be {allowed}, got a list of {len(value)}")
        low, high = (check.value(v, f"{key}[{i}]", number) for i, v in enumerate(value))
        if not high >= low or math.isinf(high - low):
            check.fail(key, f"needs low ≤ high, both finite, got [{low:g}, {high:g}]")
        return Distribution("uniform", (low, high))
    if isinstance(value, dict):
        if set(value) != {"choice"} or not isinstance(value["choice"], list) or not value["choice"]:
            check.fail(key, f"must be {allowed}")
        return Distribution("choice", tuple(check.value(v, f"{key}.choice[{i}]", number)
                                            for i, v in enumerate(value["choice"])))
    check.fail(key, f"must be {allowed}, got {type(value).__name__}")
    raise AssertionError


def _counts(check: Validator, value: Any, key: str) -> tuple[int, ...]:
    count = Field("integer", low=0, high=MAX_ROTORS)
    items = value if isinstance(value, list) else [value]
    if not items:
        check.fail(key, "needs at least one count")
    return tuple(check.value(v, f"{key}[{i}]" if isinstance(value, list) else key, count)
                 for i, v in enumerate(items))


def _rotor_sets(check: Validator, value: Any, key: str) -> tuple[tuple[int, ...], ...] | None:
    if value == "uniform":
        return None
    if not isinstance(value, list) or not value:
        check.fail(key, '"uniform" or a non-empty list of rotor lists, e.g. [[1], [1, 4]]')
    rotors = Field("rotors")
    return tuple(check.value(v, f"{key}[{i}]", rotors) for i, v in enumerate(value))


def _fault_distribution(check: Validator, table: dict) -> FaultDistribution:
    for name in table:
        if name not in FAULTS:
            check.fail(f"faults.{name}", f"unknown key (allowed here: {', '.join(FAULTS)})")
    get = lambda name: table.get(name, FAULTS[name].default)  # noqa: E731
    counts = _counts(check, get("count"), "faults.count")
    rotor_sets = _rotor_sets(check, get("rotors"), "faults.rotors")
    if rotor_sets is not None and "count" in table:
        check.fail("faults.count", "give either count (with rotors = \"uniform\") or lists of rotors, not both")
    values = {name: _distribution(check, get(name), f"faults.{name}", FAULTS[name])
              for name in ("effectiveness", "start", "ramp", "duration")}
    probability = check.value(get("total_loss_probability"), "faults.total_loss_probability",
                              FAULTS["total_loss_probability"])
    kinds = get("kind")
    kinds = (kinds,) if isinstance(kinds, str) else kinds
    if not isinstance(kinds, list | tuple) or not kinds or not all(isinstance(k, str) for k in kinds):
        check.fail("faults.kind", f"must be a kind or a non-empty list of kinds ({', '.join(FAULT_KINDS)})")
    for i, kind in enumerate(kinds):
        if kind not in FAULT_KINDS:
            check.fail(f"faults.kind[{i}]" if len(kinds) > 1 else "faults.kind",
                       f"unknown kind {kind!r} (allowed: {', '.join(FAULT_KINDS)})")
    extra = {name: _distribution(check, get(name), f"faults.{name}", FAULTS[name])
             for name in ("torque_factor", "time_constant_factor", "delay_steps")}
    return FaultDistribution(counts, rotor_sets, values["effectiveness"], values["start"], values["ramp"],
                             values["duration"], probability, tuple(kinds), **extra)


def _sweep(check: Validator, entries: Any) -> tuple[SweepAxis, ...]:
    if entries is None:
        return ()
    if not isinstance(entries, list):
        check.fail("sweep", "must be an array of tables ([[sweep]])")
    axes = []
    for n, entry in enumerate(entries, start=1):
        key = f"sweep[{n}]"
        if not isinstance(entry, dict):
            check.fail(key, "must be a table (a [[sweep]] entry)")
        for name in entry:
            if name not in SWEEP:
                check.fail(f"{key}.{name}", f"unknown key (allowed here: {', '.join(SWEEP)})")
        if "key" not in entry or "values" not in entry:
            check.fail(key, "needs key and values")
        swept = check.value(entry["key"], f"{key}.key", SWEEP["key"])
        if swept in ("faults", "name") or swept.startswith("faults."):
            check.fail(f"{key}.key", "the campaign samples the faults and names the runs; sweep another key")
        if swept == "allocation.type" or swept == "allocation":
            check.fail(f"{key}.key", "list the allocations in `allocations` instead")
        if swept == "simulation.seed":
            check.fail(f"{key}.key", "the campaign seeds every sample from its own `seed`; change that instead")
        if swept in (axis.key for axis in axes):
            check.fail(f"{key}.key", f"{swept!r} is swept twice")
        values = entry["values"]
        if not isinstance(values, list) or not values:
            check.fail(f"{key}.values", "must be a non-empty list")
        for i, value in enumerate(values):
            problem = _scenario_value_problem(value)
            if problem:
                check.fail(f"{key}.values[{i}]", problem)
        if len({isinstance(value, list) for value in values}) > 1:  # one column per axis in the campaign's rows
            check.fail(f"{key}.values", "mixes single values and lists; write every value the same way "
                                        "(e.g. [2.0, 2.0, 2.0] for 2.0)")
        axes.append(SweepAxis(swept, tuple(values)))
    return tuple(axes)


def _scenario_value_problem(value: Any) -> str | None:
    """Why `value` cannot stand in a scenario file (NaN, dates, tables), or None."""
    if isinstance(value, list):
        for item in value:
            problem = _scenario_value_problem(item)
            if problem:
                return problem
        return None
    if isinstance(value, float) and math.isnan(value):
        return "must be a number, string, boolean or list of them, not nan"
    if not isinstance(value, str | bool | int | float):
        return f"must be a number, string, boolean or list of them, got {type(value).__name__}"
    return None


def read_campaign(text: str, where: str, default_name: str = "campaign", folder: Path | None = None,
                  vehicle: str | None = None) -> Campaign:
    """Validate campaign TOML `text` (`where` names it in messages; `folder` resolves a relative base path and
    swept airframe files; `vehicle`, a shipped airframe or an absolute path, replaces the base's airframe). The
    schema only: hexarotor.campaign.load also checks the runs themselves."""

    # The airframe --vehicle names first: a bad one is its own file's error, naming its key.
    pinned = [_vehicle_airframe(vehicle)] if vehicle is not None else []
    check = Validator(where)
    text = text.removeprefix("\ufeff")
    document = read_toml(text, where, "campaign")
    top = {k: v for k, v in document.items() if k not in ("faults", "sweep", "allocations")}
    raw_log = top.get("log", [])
    if not isinstance(raw_log, list) or not all(isinstance(r, int) and not isinstance(r, bool) for r in raw_log):
        check.fail("log", f"must be a list of run numbers (integers from 0), got {raw_log!r}")
    v = check.section(top, "", TOP, tables=("faults", "[sweep]", "allocations (a list)"))
    allocations = _allocations(check, document.get("allocations", list(DEFAULT_ALLOCATIONS)))
    sweep = _sweep(check, document.get("sweep"))
    if vehicle is not None and any(axis.key == "vehicle.airframe" for axis in sweep):
        raise ScenarioError(f"--vehicle: {where} sweeps vehicle.airframe; leave --vehicle out or the sweep")
    base = v["base"]
    swept = _swept_airframes(check, sweep, folder)
    try:
        base_path = _base_path(base, folder)
        base_text = base_path.read_text(encoding="utf-8")
        flown = parse_scenario(base_text, str(base_path), base_path.stem, duration=v["duration"],
                               folder=base_path.parent, airframe=pinned[0][1] if pinned else None)
        if not pinned and not swept:  # the base scenario's own airframe flies every run
            named = read_toml(base_text, str(base_path), "scenario").get("vehicle", {}).get("airframe",
                                                                                           DEFAULT_AIRFRAME)
            reference = airframe_reference(named, base_path.parent)
            pinned = [(reference, *pin_airframe(reference, "the base scenario's vehicle.airframe"))]
    except ScenarioError as error:
        check.fail("base", str(error))
    except (OSError, UnicodeDecodeError) as error:
        check.fail("base", f"cannot read {base}: {error}")
    pinned += swept
    # Rotor numbers are checked against the largest airframe the campaign flies here, and against each cell's
    # own by check_runs.
    check.rotor_count = max([flown.rotor_count, *(airframe.rotor_count for _, airframe, _ in swept)])
    faults = _fault_distribution(check, check.table(document.get("faults"), "faults"))
    cells = 1
    for axis in sweep:
        cells *= len(axis.values)
    if v["runs"] * cells > MAX_RUNS:
        check.fail("runs", f"{v['runs']} samples × {cells} sweep cells is more than {MAX_RUNS} runs")
    logged = tuple(int(r) for r in v["log"])
    if len(logged) > MAX_LOGGED_RUNS:
        check.fail("log", f"lists {len(logged)} runs; at most {MAX_LOGGED_RUNS} may be logged")
    for i, index in enumerate(logged):
        if not 0 <= index < v["runs"] * cells:
            check.fail(f"log[{i}]", f"run {index} does not exist (runs 0 to {v['runs'] * cells - 1})")
    campaign = Campaign(
        name=v["name"] or default_name, description=v["description"], path=None, text=text, base=base,
        base_path=base_path, base_text=base_text, allocations=tuple(allocations), runs=v["runs"], seed=v["seed"],
        duration=v["duration"], shard_size=v["shard_size"], faults=faults, sweep=sweep, vehicle=vehicle,
        folder=folder, log_runs=tuple(sorted(set(logged))),
        inputs=(text_input("campaign", where, text, "campaign"), text_input("base", str(base_path), base_text,
                                                                            "scenario"),
                *(pin for _, _, pin in pinned)),
        airframes=tuple((reference, airframe) for reference, airframe, _ in pinned),
    )
    return campaign


def _vehicle_airframe(vehicle: str) -> tuple[str, Airframe, Input]:
    """The airframe --vehicle names (a shipped name, or a file relative to the working folder), pinned; a missing
    one is an error naming --vehicle, a bad table names its own file and key (as `run --vehicle` does)."""
    try:
        return (vehicle, *pin_airframe(vehicle, "--vehicle"))
    except ScenarioError as error:
        message = str(error)
        raise ScenarioError(f"--vehicle: {message}" if "no such airframe" in message else message) from None


def _swept_airframes(check: Validator, sweep: tuple[SweepAxis, ...],
                     folder: Path | None) -> list[tuple[str, Airframe, Input]]:
    """Every airframe a sweep of vehicle.airframe names (files relative to the campaign file), pinned: (the runs'
    reference, the airframe, its pin). A value is checked as a scenario's vehicle.airframe is."""
    found = []
    for n, axis in enumerate(sweep, start=1):
        if axis.key != "vehicle.airframe":
            continue
        for i, value in enumerate(axis.values):
            key = f"sweep[{n}].values[{i}]"
            check.value(value, key, VEHICLE["airframe"])
            try:
                resolve_airframe(value, folder)  # a missing file named relative to the campaign file
                reference = airframe_reference(value, folder)
                found.append((reference, *pin_airframe(reference, key)))
            except ScenarioError as error:
                check.fail(key, str(error).replace("relative to the scenario file", "relative to the campaign file"))
    return found


def _allocations(check: Validator, value: Any) -> tuple[str, ...]:
    allowed = tuple(plugins("allocation"))
    if not isinstance(value, list) or not value:
        check.fail("allocations", f"must be a non-empty list of allocation types ({', '.join(allowed)})")
    for i, name in enumerate(value):
        if name not in allowed:
            check.fail(f"allocations[{i}]", f"unknown allocation {name!r} (allowed: {', '.join(allowed)})")
    if len(set(value)) != len(value):
        check.fail("allocations", "lists an allocation twice")
    return tuple(value)


def _base_path(base: str, folder: Path | None) -> Path:
    if folder is not None and not Path(base).is_absolute() and (folder / base).is_file():
        return folder / base
    return resolve(base)


def read_campaign_file(name_or_path: str, vehicle: str | None = None) -> Campaign:
    """Read a campaign file (a path, or the name of a shipped one in scenarios/campaigns/) against the schema;
    `vehicle` (a shipped airframe or a file relative to the working folder) replaces its base scenario's
    airframe."""
    from dataclasses import replace

    from hexarotor.scenario.parse import SCENARIOS_DIR

    path = Path(name_or_path)
    shipped = SCENARIOS_DIR / "campaigns" / f"{name_or_path}.toml"
    if not path.is_file() and "/" not in name_or_path and shipped.is_file():
        path = shipped
    try:
        if not path.is_file():
            raise ScenarioError(f"{name_or_path}: no such campaign file" + (
                " (shipped: " + ", ".join(p.stem for p in sorted((SCENARIOS_DIR / "campaigns").glob("*.toml")))
                + ")" if (SCENARIOS_DIR / "campaigns").is_dir() else ""))
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{name_or_path}: cannot read: {error}") from None
    if vehicle is not None and vehicle not in shipped_airframes():
        try:
            vehicle = str(resolve_airframe(vehicle, Path.cwd()).resolve())
        except ScenarioError as error:
            raise ScenarioError(f"--vehicle: {error}") from None
    return replace(read_campaign(text, str(path), path.stem, path.parent, vehicle), path=path)
