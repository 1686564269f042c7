"""The runs of a campaign: run i as a scenario document (and TOML text), sampled from the campaign's fault
distribution with a generator seeded by (campaign seed, sample), so that a run is a pure function of
(file, seed, i), whatever shard, worker or batch flies it."""

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hexarotor.campaign.file import Campaign, FaultDistribution
from hexarotor.campaign.inputs import airframe_reference
from hexarotor.engine.simulation import last_control_time
from hexarotor.io.toml_text import dumps
from hexarotor.plugins.registry import plugins
from hexarotor.scenario.build import build_model_for, build_simulation
from hexarotor.scenario.parse import SHARED_OPTIONS, Scenario, parse_scenario
from hexarotor.scenario.schema import MAX_INTEGER, ScenarioError, read_toml
from hexarotor.vehicle.airframe import DEFAULT_AIRFRAME, Airframe, load_airframe


@dataclass(frozen=True)
class SampledFault:
    """The fault of one run (one [[faults]] entry): rotors (1-based), their Λ, start, ramp, how long it lasts."""

    rotors: tuple[int, ...]
    effectiveness: tuple[float, ...]
    start: float
    ramp: float
    duration: float
    #: The campaign's fault kind (hexarotor.campaign.file.FAULT_KINDS) and its own value: propeller_damage's
    #: torque factor, sluggish's time-constant factor, delayed's steps.
    kind: str = "loss_of_effectiveness"
    value: float = 0.0

    def entry(self) -> dict[str, Any]:
        """The [[faults]] table of a scenario."""
        rotors = list(self.rotors)
        if self.kind == "loss_of_effectiveness":
            entry: dict[str, Any] = {"type": "loss_of_effectiveness", "rotors": rotors,
                                     "effectiveness": list(self.effectiveness), "start": self.start,
                                     "ramp": self.ramp}
        elif self.kind == "propeller_damage":
            entry = {"type": "propeller_damage", "rotors": rotors, "thrust_factor": min(self.effectiveness),
                     "torque_factor": self.value, "start": self.start}
        elif self.kind == "sluggish":
            entry = {"type": "sluggish", "rotors": rotors, "factor": self.value, "start": self.start}
        elif self.kind == "delayed":
            entry = {"type": "delayed", "rotors": rotors, "steps": int(self.value), "start": self.start}
        else:  # propeller_lost, motor_off, stuck (frozen where it is)
            entry = {"type": self.kind, "rotors": rotors, "start": self.start}
        if math.isfinite(self.duration):
            entry["end"] = self.start + (self.ramp if self.kind == "loss_of_effectiveness" else 0.0) + self.duration
        return entry

    def final_effectiveness(self, rotor_count: int) -> np.ndarray:
        """Λ of all N rotors once the fault has fully set in (0 for a lost propeller or a motor switched off,
        the thrust factor of a damaged propeller, 1 where the fault leaves k_T as it was)."""
        values = np.ones(rotor_count)
        for rotor, value in zip(self.rotors, self.effectiveness, strict=True):
            if self.kind in ("loss_of_effectiveness",):
                values[rotor - 1] = value
            elif self.kind == "propeller_damage":
                values[rotor - 1] = min(self.effectiveness)
            elif self.kind in ("propeller_lost", "motor_off"):
                values[rotor - 1] = 0.0
        return values


def sample_fault(distribution: FaultDistribution, rng: np.random.Generator, rotor_count: int) -> SampledFault | None:
    """One draw of the distribution for a vehicle of `rotor_count` rotors (None when no rotor fails). Always draws
    in the same order: a count, a permutation of the N rotors, a rotor set, then N (Λ, total loss) pairs, the start,
    ramp and duration, so for N = 6 the stream is the one the campaigns published before airframes had N."""
    count_choice = distribution.count[min(int(rng.random() * len(distribution.count)), len(distribution.count) - 1)]
    permutation = rng.permutation(rotor_count) + 1
    set_choice = rng.random()
    if distribution.rotor_sets is None:
        rotors = tuple(sorted(int(r) for r in permutation[:count_choice]))
    else:
        sets = distribution.rotor_sets
        rotors = sets[min(int(set_choice * len(sets)), len(sets) - 1)]
    values = []
    for _ in range(rotor_count):  # one Λ and one total-loss draw per rotor slot, used or not
        value = distribution.effectiveness.sample(rng)
        lost = rng.random() < distribution.total_loss_probability
        values.append(0.0 if lost else value)
    start = distribution.start.sample(rng)
    ramp = distribution.ramp.sample(rng)
    duration = distribution.duration.sample(rng)
    if not rotors:
        return None
    return SampledFault(rotors, tuple(values[: len(rotors)]), start, ramp, duration)


def _with_kind(distribution: FaultDistribution, rng: np.random.Generator,
               fault: SampledFault | None) -> SampledFault | None:
    """The fault with its kind drawn uniformly from the campaign's, and that kind's value (always three draws: a
    kind, a torque factor, then a time-constant factor and a delay)."""
    kinds = distribution.kinds
    kind = kinds[min(int(rng.random() * len(kinds)), len(kinds) - 1)]
    values = {"propeller_damage": distribution.torque_factor.sample(rng),
              "sluggish": distribution.time_constant_factor.sample(rng),
              "delayed": float(round(distribution.delay_steps.sample(rng)))}
    if fault is None:
        return None
    if kind == "propeller_damage" and min(fault.effectiveness) == 0.0:
        kind = "propeller_lost"  # no thrust left: the propeller is gone
    return replace(fault, kind=kind, value=values.get(kind, 0.0))


@dataclass(frozen=True)
class Run:
    """Run i: its sample, its sweep cell and values, its fault and its sensor seed."""

    index: int
    sample: int
    cell: int
    sweep: tuple[tuple[str, Any], ...]
    fault: SampledFault | None
    seed: int
    rotor_count: int = 6


def run(campaign: Campaign, index: int) -> Run:
    """Run `index` (0 ≤ index < total_runs) of the campaign."""
    cells = campaign.cells
    if not 0 <= index < campaign.total_runs:
        raise ScenarioError(f"--scenario: run {index} does not exist (runs 0 to {campaign.total_runs - 1})")
    sample, cell = divmod(index, len(cells))
    rng = np.random.default_rng([campaign.seed, sample])
    rotors = cell_rotor_count(campaign, cell)
    fault = sample_fault(campaign.faults, rng, rotors)
    seed = int(rng.integers(0, MAX_INTEGER, endpoint=True))
    if not campaign.faults.only_loss_of_effectiveness:  # drawn after everything else: older streams unchanged
        fault = _with_kind(campaign.faults, rng, fault)
    sweep = tuple((axis.key, value) for axis, value in zip(campaign.sweep, cells[cell], strict=True))
    return Run(index, sample, cell, sweep, fault, seed, rotors)


def _set(document: dict[str, Any], key: str, value: Any) -> None:
    table, _, name = key.rpartition(".")
    target = document
    for part in filter(None, table.split(".")):
        child = target.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{key}: {part} is not a table")
        target = child
    target[name] = value


def _base_document(campaign: Campaign) -> dict[str, Any]:
    """The base scenario's document (a fresh one each time) with the campaign's --vehicle; an airframe file the
    base names is resolved relative to the base scenario."""
    document = read_toml(campaign.base_text, campaign.source, "scenario")
    vehicle = document.get("vehicle")
    if isinstance(vehicle, dict) and "airframe" in vehicle:
        vehicle["airframe"] = airframe_reference(vehicle["airframe"], campaign.base_path.parent)
    if campaign.vehicle is not None:
        _set(document, "vehicle.airframe", campaign.vehicle)
    return document


def _apply_sweep(campaign: Campaign, document: dict[str, Any], cell_values: tuple[tuple[str, Any], ...]) -> None:
    """Set a sweep cell's values (a swept airframe file is relative to the campaign file)."""
    for key, value in cell_values:
        _set(document, key, airframe_reference(value, campaign.folder) if key == "vehicle.airframe" else value)


def cell_document(campaign: Campaign, cell_values: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    """The base scenario's document with the campaign's --vehicle and a sweep cell's values."""
    document = _base_document(campaign)
    _apply_sweep(campaign, document, cell_values)
    return document


def pinned_airframe(campaign: Campaign, document: dict[str, Any]) -> Airframe | None:
    """The airframe a run's document names, as the campaign read it when it was loaded (None if it pinned none:
    then the run's parse reads the file and names what is wrong with it)."""
    vehicle = document.get("vehicle", {})
    name = vehicle.get("airframe", DEFAULT_AIRFRAME) if isinstance(vehicle, dict) else DEFAULT_AIRFRAME
    return campaign.airframe(name) if isinstance(name, str) else None


def cell_rotor_count(campaign: Campaign, cell: int) -> int:
    """N of the airframe that sweep cell `cell` flies (the fault draw depends on it)."""
    values = tuple((axis.key, value) for axis, value in zip(campaign.sweep, campaign.cells[cell], strict=True))
    document = cell_document(campaign, values)
    airframe = pinned_airframe(campaign, document)
    if airframe is not None:
        return airframe.rotor_count
    vehicle = document.get("vehicle", {})
    name = vehicle.get("airframe", DEFAULT_AIRFRAME) if isinstance(vehicle, dict) else DEFAULT_AIRFRAME
    try:
        return load_airframe(name).rotor_count if isinstance(name, str) else 6
    except ScenarioError:
        return 6  # the cell's own parse names the bad airframe


def rotor_columns(campaign: Campaign) -> int:
    """Effectiveness columns of the campaign's rows: the largest N of the airframes it flies."""
    return max(cell_rotor_count(campaign, cell) for cell in range(len(campaign.cells)))


def scenario_document(campaign: Campaign, spec: Run, allocation: str) -> dict[str, Any]:
    """The base scenario's document with the run's name, faults, sweep values, seed and allocation."""
    document = _base_document(campaign)
    document["name"] = f"{campaign.name}-{spec.index:06d}"
    document["description"] = (f"run {spec.index} of campaign {campaign.name} (sample {spec.sample}, cell "
                               f"{spec.cell}), on {campaign.base}")
    if campaign.duration is not None:
        document["duration"] = campaign.duration
    document.setdefault("simulation", {})["seed"] = spec.seed
    allocation_table = document.setdefault("allocation", {})
    allocation_table["type"] = allocation
    _apply_sweep(campaign, document, spec.sweep)
    document["faults"] = [spec.fault.entry()] if spec.fault is not None else []
    if not document["faults"]:
        del document["faults"]
    return document


def scenario_text(campaign: Campaign, index: int, allocation: str | None = None) -> str:
    """Run `index` as ordinary scenario TOML (flown with `allocation`, default the campaign's first)."""
    spec = run(campaign, index)
    allocation = allocation or campaign.allocations[0]
    others = ", ".join(a for a in campaign.allocations if a != allocation)
    header = (f"# Run {index} of campaign {campaign.name} ({campaign.source}), seed {campaign.seed}.\n"
              + (f"# The campaign also flies it with: {others} (hexarotor run FILE --allocation NAME).\n"
                 if others else ""))
    return header + dumps(scenario_document(campaign, spec, allocation))


def scenario(campaign: Campaign, spec: Run, allocation: str) -> Scenario:
    """Run `spec` flown by `allocation`, parsed from its own TOML text exactly as `hexarotor run` would, on the
    airframe the campaign pinned (the one its file named when the campaign was loaded, whatever the file says now)."""
    document = scenario_document(campaign, spec, allocation)
    return parse_scenario(dumps(document), f"{campaign.source} run {spec.index}", f"{campaign.name}-{spec.index:06d}",
                          airframe=pinned_airframe(campaign, document))


_MODELS: dict[tuple, Any] = {}


def physics_key(s: Scenario) -> tuple:
    """What a compiled model depends on: flights with equal keys can share one."""
    return (s.airframe, s.vehicle, s.timestep, s.integrator)


def shared_model(s: Scenario) -> Any:
    """One compiled model per vehicle, timestep and integrator (a build costs ≈40 ms; the flights share it)."""
    key = physics_key(s)
    if key not in _MODELS:
        if len(_MODELS) > 64:
            _MODELS.clear()
        _MODELS[key] = build_model_for(s)
    return _MODELS[key]


def _check_fault_start(campaign: Campaign, spec: Run, where: str, axes: str) -> None:
    """The latest fault start the campaign can draw must come by the last control step of the cell's flights."""
    document = scenario_document(campaign, spec, campaign.allocations[0])
    document.pop("faults", None)
    try:
        cell = parse_scenario(dumps(document), f"{campaign.source} run {spec.index}",
                              airframe=pinned_airframe(campaign, document))
    except ScenarioError:
        return  # the cell itself is wrong: its own parse names the key
    last = last_control_time(cell.duration, cell.control_rate)
    if campaign.faults.start.high > last + 1e-9:
        raise ScenarioError(f"{where}: faults.start: {campaign.faults.start.high!r} s is after the flights' last "
                            f"control step ({last:.9g} s{'; ' + axes if axes else ''}): such a run would fly no fault")


def check_runs(campaign: Campaign, where: str) -> None:
    """Parse and build the first sample of every sweep cell with every allocation, and the extremes of the fault
    distribution, so that a bad sweep value (one the schema allows but the vehicle does not, such as a
    [model_error] that leaves the believed vehicle unable to allocate) or fault range is a one-line error before
    any flight."""
    cells = len(campaign.cells)
    faults = campaign.faults
    may_fail = faults.rotor_sets is not None or max(faults.count) > 0
    flown_plugins: dict[str, dict[str, None]] = {stage: {} for stage in SHARED_OPTIONS}  # (ordered sets)
    for cell in range(cells):
        spec = run(campaign, cell)
        axes = ", ".join(f"{k} = {v!r}" for k, v in spec.sweep)
        if may_fail:
            _check_fault_start(campaign, spec, where, axes)
        rotors = cell_rotor_count(campaign, cell)
        problem = None
        if max(faults.count) > rotors:
            problem = f"faults.count: {max(faults.count)} rotors to fail, but the airframe has {rotors}"
        for rotor_set in faults.rotor_sets or ():
            if max(rotor_set) > rotors:
                problem = f"faults.rotors: rotor {max(rotor_set)} does not exist (the airframe has {rotors} rotors)"
        if problem:
            raise ScenarioError(f"{where}: run {cell} ({axes or 'no sweep'}): {problem}")
        for allocation in campaign.allocations:
            try:
                flown = scenario(campaign, spec, allocation)
                build_simulation(flown, shared_model(flown))
            except ScenarioError as error:
                message = str(error)  # named by where it was parsed, or by the run's name once built
                for prefix in (f"{campaign.source} run {spec.index}: ", f"{campaign.name}-{spec.index:06d}: "):
                    message = message.removeprefix(prefix)
                raise ScenarioError(f"{where}: run {cell} ({axes or 'no sweep'}, {allocation}): {message}") from None
            flown_plugins["controller"][flown.controller] = None
            flown_plugins["allocation"][flown.allocation] = None
    _check_sweeps_are_read(campaign, flown_plugins, where)


def _check_sweeps_are_read(campaign: Campaign, flown: dict[str, dict[str, None]], where: str) -> None:
    """A swept key of a table that holds every plug-in's keys (controller, allocation) must be one that some flown
    plug-in reads: otherwise every cell flies the same flights (e.g. allocation.leakage, robust's, swept for the
    nominal and adaptive allocations)."""
    for n, axis in enumerate(campaign.sweep, start=1):
        stage, _, name = axis.key.partition(".")
        if stage not in flown or not name or name == "type":
            continue
        registered = plugins(stage)
        if any(name in registered[kind].fields for kind in flown[stage] if kind in registered):
            continue
        readers = [kind for kind, plugin in registered.items() if name in plugin.fields]
        raise ScenarioError(
            f"{where}: sweep[{n}].key: {axis.key!r} is read by none of the {stage}s the campaign flies "
            f"({', '.join(flown[stage])}), so every cell would fly the same flights"
            + (f"; {', '.join(readers)} read{'s' if len(readers) == 1 else ''} it" if readers else ""))
