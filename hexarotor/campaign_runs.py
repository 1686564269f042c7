"""The runs of a campaign: run i as a scenario document (and TOML text), sampled from the campaign's fault
distribution with a generator seeded by (campaign seed, sample), so that a run is a pure function of
(file, seed, i), whatever shard, worker or batch flies it."""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexarotor.campaign_file import ROTORS, Campaign, FaultDistribution
from hexarotor.scenario import Scenario, parse_scenario
from hexarotor.schema import MAX_INTEGER, ScenarioError, read_toml
from hexarotor.setup import build_model_for, build_simulation
from hexarotor.simulation import last_control_time
from hexarotor.toml_text import dumps


@dataclass(frozen=True)
class SampledFault:
    """The fault of one run (one [[faults]] entry): rotors (1-based), their Λ, start, ramp, how long it lasts."""

    rotors: tuple[int, ...]
    effectiveness: tuple[float, ...]
    start: float
    ramp: float
    duration: float

    def entry(self) -> dict[str, Any]:
        """The [[faults]] table of a scenario."""
        entry: dict[str, Any] = {"type": "loss_of_effectiveness", "rotors": list(self.rotors),
                                 "effectiveness": list(self.effectiveness), "start": self.start,
                                 "ramp": self.ramp}
        if math.isfinite(self.duration):
            entry["end"] = self.start + self.ramp + self.duration
        return entry

    def final_effectiveness(self) -> np.ndarray:
        """Λ of all rotors once the fault has fully set in (6)."""
        values = np.ones(ROTORS)
        for rotor, value in zip(self.rotors, self.effectiveness, strict=True):
            values[rotor - 1] = value
        return values


def sample_fault(distribution: FaultDistribution, rng: np.random.Generator) -> SampledFault | None:
    """One draw of the distribution (None when no rotor fails). Always draws in the same order."""
    count_choice = distribution.count[min(int(rng.random() * len(distribution.count)), len(distribution.count) - 1)]
    permutation = rng.permutation(ROTORS) + 1
    set_choice = rng.random()
    if distribution.rotor_sets is None:
        rotors = tuple(sorted(int(r) for r in permutation[:count_choice]))
    else:
        sets = distribution.rotor_sets
        rotors = sets[min(int(set_choice * len(sets)), len(sets) - 1)]
    values = []
    for _ in range(ROTORS):  # one Λ and one total-loss draw per rotor slot, used or not
        value = distribution.effectiveness.sample(rng)
        lost = rng.random() < distribution.total_loss_probability
        values.append(0.0 if lost else value)
    start = distribution.start.sample(rng)
    ramp = distribution.ramp.sample(rng)
    duration = distribution.duration.sample(rng)
    if not rotors:
        return None
    return SampledFault(rotors, tuple(values[: len(rotors)]), start, ramp, duration)


@dataclass(frozen=True)
class Run:
    """Run i: its sample, its sweep cell and values, its fault and its sensor seed."""

    index: int
    sample: int
    cell: int
    sweep: tuple[tuple[str, Any], ...]
    fault: SampledFault | None
    seed: int


def run(campaign: Campaign, index: int) -> Run:
    """Run `index` (0 ≤ index < total_runs) of the campaign."""
    cells = campaign.cells
    if not 0 <= index < campaign.total_runs:
        raise ScenarioError(f"--scenario: run {index} does not exist (runs 0 to {campaign.total_runs - 1})")
    sample, cell = divmod(index, len(cells))
    rng = np.random.default_rng([campaign.seed, sample])
    fault = sample_fault(campaign.faults, rng)
    seed = int(rng.integers(0, MAX_INTEGER, endpoint=True))
    sweep = tuple((axis.key, value) for axis, value in zip(campaign.sweep, cells[cell], strict=True))
    return Run(index, sample, cell, sweep, fault, seed)


def _set(document: dict[str, Any], key: str, value: Any) -> None:
    table, _, name = key.rpartition(".")
    target = document
    for part in filter(None, table.split(".")):
        child = target.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{key}: {part} is not a table")
        target = child
    target[name] = value


def scenario_document(campaign: Campaign, spec: Run, allocation: str) -> dict[str, Any]:
    """The base scenario's document with the run's name, faults, sweep values, seed and allocation."""
    document = read_toml(campaign.base_text, campaign.source, "scenario")  # a fresh document each time
    document["name"] = f"{campaign.name}-{spec.index:06d}"
    document["description"] = (f"run {spec.index} of campaign {campaign.name} (sample {spec.sample}, cell "
                               f"{spec.cell}), on {campaign.base}")
    if campaign.duration is not None:
        document["duration"] = campaign.duration
    document.setdefault("simulation", {})["seed"] = spec.seed
    allocation_table = document.setdefault("allocation", {})
    allocation_table["type"] = allocation
    for key, value in spec.sweep:
        _set(document, key, value)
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
    """Run `spec` flown by `allocation`, parsed from its own TOML text exactly as `hexarotor run` would."""
    text = dumps(scenario_document(campaign, spec, allocation))
    return parse_scenario(text, f"{campaign.source} run {spec.index}", f"{campaign.name}-{spec.index:06d}")


_MODELS: dict[tuple, Any] = {}


def physics_key(s: Scenario) -> tuple:
    """What a compiled model depends on: flights with equal keys can share one."""
    return (s.vehicle, s.timestep, s.integrator)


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
        cell = parse_scenario(dumps(document), f"{campaign.source} run {spec.index}")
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
    for cell in range(cells):
        spec = run(campaign, cell)
        axes = ", ".join(f"{k} = {v!r}" for k, v in spec.sweep)
        if may_fail:
            _check_fault_start(campaign, spec, where, axes)
        for allocation in campaign.allocations:
            try:
                flown = scenario(campaign, spec, allocation)
                build_simulation(flown, shared_model(flown))
            except ScenarioError as error:
                message = str(error)  # named by where it was parsed, or by the run's name once built
                for prefix in (f"{campaign.source} run {spec.index}: ", f"{campaign.name}-{spec.index:06d}: "):
                    message = message.removeprefix(prefix)
                raise ScenarioError(f"{where}: run {cell} ({axes or 'no sweep'}, {allocation}): {message}") from None
