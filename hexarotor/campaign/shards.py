"""Flying a campaign: shards of runs on the batched engine, in worker processes or on a Dask cluster, each shard
written atomically as a Parquet file with a manifest of what is done, so that an interrupted campaign resumes
without repeating or skipping a run. The rows are the same whatever the executor, worker count, shard or batch.
"""

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hexarotor.campaign.file import Campaign
from hexarotor.campaign.inputs import changes, compared
from hexarotor.campaign.runs import Run, physics_key, rotor_columns, run, scenario, shared_model
from hexarotor.faults.feasibility import thrust_margin
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle.controllability import hover_acai

MANIFEST = "manifest.json"
SHARDS = "shards"
#: Reference samples searched for the peak feedforward wrench of a base scenario.
PEAK_SAMPLES = 1000
#: Flights of one batch of a campaign flown in its own process (`--batch-size`): `hexarotor bench`'s batch.
BATCH_FLIGHTS = 256
#: Metrics stored per flight (hexarotor.engine.metrics.Metrics fields).
METRICS = ("position_rms_m", "position_max_m", "attitude_rms_deg", "attitude_max_deg",
           "post_fault_position_rms_m", "post_fault_position_max_m", "final_position_rms_m", "max_thrust_n",
           "saturated_fraction", "recovery_time_s")


#: A crashed flight's time (s), impact speed (m/s) and tilt at the impact (deg), beside crash_reason.
CRASH_COLUMNS = ("crash_time_s", "crash_impact_speed_m_s", "crash_tilt_deg")


class CampaignError(ScenarioError):
    """A campaign cannot go on (bad output folder, a resume that does not match); one line for the user."""


def digest(campaign: Campaign) -> str:
    """What a resume must match: the number of runs and every file the flights read (the campaign file, the base
    scenario, each airframe flown, and which names it), by content (hexarotor.campaign.inputs: a comment changes
    nothing)."""
    pins = [[pin.role, sorted(compared(dict(pin.content)).items())] for pin in campaign.inputs]
    return hashlib.sha256(json.dumps({"runs": campaign.runs, "inputs": pins}).encode()).hexdigest()


def legacy_digest(campaign: Campaign) -> str:
    """The digest of a manifest without `inputs` (hexarotor before airframes were pinned): the campaign file's and
    the base scenario's texts, the number of runs and the --vehicle string."""
    h = hashlib.sha256()
    for part in (campaign.text, campaign.base_text, str(campaign.runs), campaign.vehicle or ""):
        h.update(part.encode() + b"\0")
    return h.hexdigest()


def shard_ranges(campaign: Campaign) -> list[range]:
    """The runs of each shard, in order."""
    size, total = campaign.shard_size, campaign.total_runs
    return [range(start, min(start + size, total)) for start in range(0, total, size)]


# Flying one shard ------------------------------------------------------------------------------------------------

_PEAKS: dict[Any, Any] = {}


def _peak_wrench(simulation, duration: float) -> np.ndarray:
    """The feedforward wrench of the reference where it demands the most force: the controller's W_des at zero
    tracking error (the state on the reference), over PEAK_SAMPLES instants of the flight."""
    from hexarotor.controllers.kernel import CONTROLLER_ARGUMENTS
    from hexarotor.controllers.state_layout import REF_BODY_RATE, REF_ROTATION, REFERENCE_SIZE
    from hexarotor.engine.layout import MEASURED_SIZE
    from hexarotor.physics.rotors import FEEDBACK_EXTRAS

    controller = simulation.controller.kernel()
    position, attitude = simulation.position_reference.kernel(), simulation.attitude_reference.kernel()
    reference = np.zeros(REFERENCE_SIZE)
    state = np.zeros(MEASURED_SIZE)  # (no specific force measured: its flag 0)
    wrench, xi, errors = np.zeros(6), np.zeros(6), np.zeros(controller_errors(simulation))
    # a controller that asks for the rotor-speed feedback gets none (FEEDBACK_NONE)
    asked = (np.zeros(simulation.vehicle.rotor_count + FEEDBACK_EXTRAS),)[:controller.arguments - CONTROLLER_ARGUMENTS]
    best, best_force = np.zeros(6), -1.0
    for t in np.linspace(0.0, duration, PEAK_SAMPLES):
        position.function(float(t), position.parameters, reference[0:9])
        attitude.function(float(t), attitude.parameters, reference[9:REFERENCE_SIZE])
        state[0:6] = reference[0:6]
        state[6:9] = reference[9:12]
        state[9:12] = reference[REF_BODY_RATE]
        rotation = reference[REF_ROTATION].reshape(3, 3)
        controller.function(state, rotation, reference, controller.parameters, wrench, xi, errors, *asked)
        force = float(np.linalg.norm(wrench[:3]))
        if force > best_force:
            best, best_force = wrench.copy(), force
    return best


def controller_errors(simulation) -> int:
    """Width of the controller's error columns."""
    return sum(width for _, width in simulation.layout.error_fields)


def _flight_rows(campaign: Campaign, specs: list[Run], threads: int = 1,
                 flying: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """The rows of the runs `specs`, every flight of a model in one batch on `threads` threads (MuJoCo's);
    `flying(runs)`: how many runs' worth of flights are flown so far, during the flights."""
    from hexarotor.engine import BatchFlight
    from hexarotor.scenario.build import build_simulation

    flights, rows = [], []
    for spec in specs:
        for allocation in campaign.allocations:
            flown = scenario(campaign, spec, allocation)
            flights.append((spec, allocation, flown, build_simulation(flown, model=shared_model(flown))))
    groups: dict[tuple, list[int]] = {}
    for i, (_, _, flown, simulation) in enumerate(flights):  # one batch per model and per log layout
        groups.setdefault((physics_key(flown), simulation.layout.error_fields), []).append(i)
    results: list[Any] = [None] * len(flights)
    logs = _time_series(campaign, flights)
    before = 0
    for members in groups.values():
        batch = BatchFlight([flights[i][3] for i in members], threads=threads)
        share = len(members) / len(campaign.allocations)
        report = None if flying is None else (
            lambda fraction, before=before, share=share: flying(before + fraction * share))
        before += share
        try:
            flown = batch.run([[logs[i]] if i in logs else [] for i in members], report)
        except BaseException:
            for i in members:
                if i in logs:
                    logs[i].discard()
            raise
        for i, result in zip(members, flown, strict=True):
            results[i] = result
            if i in logs:
                logs[i].close()
            if result.status in ("interrupted", "terminated"):
                raise KeyboardInterrupt
    feasibility: dict[tuple[int, int], dict[str, Any]] = {}
    columns = rotor_columns(campaign)
    for (spec, allocation, flown, simulation), result in zip(flights, results, strict=True):
        key = (spec.sample, spec.cell)
        if key not in feasibility:
            feasibility[key] = _feasibility(spec, flown, simulation)
        rows.append(_row(spec, allocation, result, feasibility[key], len(results), columns, flown.seed))
    return rows


def _time_series(campaign: Campaign, flights: list[tuple]) -> dict[int, Any]:
    """The Parquet time-series sinks of the flights whose run the campaign's `log` lists (flight index → sink),
    written into `campaign.log_folder` (none before the campaign has a folder)."""
    if not campaign.log_runs or campaign.log_folder is None:
        return {}
    from hexarotor.io.timeseries import TimeSeriesLog

    logged = set(campaign.log_runs)
    sinks = {}
    for i, (spec, allocation, flown, simulation) in enumerate(flights):
        if spec.index in logged:
            campaign.log_folder.mkdir(parents=True, exist_ok=True)
            path = campaign.log_folder / f"{campaign.name}-{spec.index:06d}-{allocation}.parquet"
            metadata = {"campaign": campaign.name, "run": str(spec.index), "scenario": flown.name,
                        "allocation": allocation, "seed": str(flown.seed)}
            sinks[i] = TimeSeriesLog(path, simulation.vehicle.rotor_count, metadata,
                                     simulation.layout.sensor_columns)
    return sinks


def _feasibility(spec: Run, flown, simulation) -> dict[str, Any]:
    vehicle = simulation.vehicle
    rotors = simulation.vehicle.rotor_count
    effectiveness = spec.fault.final_effectiveness(rotors) if spec.fault is not None else np.ones(rotors)
    peak_key = (physics_key(flown), flown.position_reference, flown.attitude_reference, flown.controller,
                json.dumps(flown.controller_options, sort_keys=True, default=str), flown.duration)
    if peak_key not in _PEAKS:
        _PEAKS[peak_key] = _peak_wrench(simulation, flown.duration)
    hover_wrench = vehicle.allocation_matrix @ vehicle.hover_thrust()
    hover = thrust_margin(vehicle.allocation_matrix, hover_wrench, effectiveness, vehicle.thrust_min,
                          vehicle.thrust_max)
    peak = thrust_margin(vehicle.allocation_matrix, _PEAKS[peak_key], effectiveness, vehicle.thrust_min,
                         vehicle.thrust_max)
    return {"hover_feasible": hover.feasible, "hover_margin_n": hover.margin_n,
            "peak_feasible": peak.feasible, "peak_margin_n": peak.margin_n,
            "acai": _acai(vehicle, effectiveness)}


def _acai(vehicle, effectiveness: np.ndarray) -> float | None:
    """The ACAI at hover with the fault's final effectiveness (thrust range Λᵢ[T_min, T_max]); None for unlimited
    rotors."""
    if not vehicle.thrust_limited:
        return None
    return hover_acai(vehicle.allocation_matrix, vehicle.mass * vehicle.gravity, effectiveness * vehicle.thrust_min,
                      effectiveness * vehicle.thrust_max)


def _row(spec: Run, allocation: str, result, feasibility: dict[str, Any], batch_size: int, rotor_columns: int,
         seed: int | None = None) -> dict[str, Any]:
    """One Parquet row; `rotor_columns` effectiveness columns (the campaign's largest N; NaN past the run's N)."""
    fault = spec.fault
    effectiveness = fault.final_effectiveness(spec.rotor_count) if fault is not None else np.ones(spec.rotor_count)
    padded = np.full(rotor_columns, np.nan)
    padded[:effectiveness.size] = effectiveness
    row: dict[str, Any] = {"run": spec.index, "sample": spec.sample, "cell": spec.cell, "allocation": allocation,
                           "seed": spec.seed if seed is None else seed}  # the flown one (a swept seed wins)
    for key, value in spec.sweep:
        row[f"sweep.{key}"] = value
    row.update({
        "fault_kind": fault.kind if fault else "",
        "fault_rotors": ",".join(str(r) for r in fault.rotors) if fault else "",
        "fault_count": len(fault.rotors) if fault else 0,
        **{f"effectiveness_{i + 1}": float(padded[i]) for i in range(rotor_columns)},
        "weakest_effectiveness": float(effectiveness.min()),
        "total_loss": bool(np.any(effectiveness == 0.0)),
        "fault_start_s": fault.start if fault else None,
        "fault_ramp_s": fault.ramp if fault else None,
        "fault_duration_s": fault.duration if fault else None,
        **feasibility,
        "status": result.status if result is not None else "error",
        "steps": result.steps if result is not None else 0,
        "sim_time_s": result.sim_time_s if result is not None else 0.0,
        "wall_time_s": result.wall_time_s / batch_size if result is not None else 0.0,
        "error": "",
    })
    # A crash's record (hexarotor.physics.ground.crash_record): empty / None (null) for a flight that did not crash.
    crash = result.crash if result is not None and result.crash is not None else {}
    row["crash_reason"] = crash.get("reason", "")
    for name in CRASH_COLUMNS:
        row[name] = float(crash[name.removeprefix("crash_")]) if crash else None
    metrics = result.metrics.to_json() if result is not None else {}
    for name in METRICS:
        row[name] = metrics.get(name)
    return row


def fly_shard(campaign: Campaign, runs: Iterable[int], threads: int = 1) -> list[dict[str, Any]]:
    """The rows (one per run and allocation, in run then allocation order) of the given runs, flown on `threads`
    threads. A run whose flight raises is a row with status `error` and the message, not a failed shard."""
    specs = [run(campaign, i) for i in runs]
    try:
        return _flight_rows(campaign, specs, threads)
    except KeyboardInterrupt:
        raise
    except Exception:  # fly each run alone to find the one that fails
        rows = []
        for spec in specs:
            try:
                rows.extend(_flight_rows(campaign, [spec], threads))
            except KeyboardInterrupt:
                raise
            except Exception as error:
                for allocation in campaign.allocations:
                    row = _row(spec, allocation, None, {"hover_feasible": None, "hover_margin_n": None,
                                                        "peak_feasible": None, "peak_margin_n": None,
                                                        "acai": None}, 1,
                               rotor_columns(campaign))
                    row["error"] = f"run {spec.index}: {type(error).__name__}: {error}"[:500]
                    rows.append(row)
        return rows


def fly_shards(campaign: Campaign, shards: dict[int, range], threads: int = 1,
               flying: Callable[[float], None] | None = None) -> list[tuple[int, list]]:
    """The rows of several shards (index → runs) flown together: all their flights of a model in one batch on
    `threads` threads, each shard's rows as fly_shard gives them, in the shards' order (`flying`: as for
    _flight_rows). If a flight raises, the shards are flown one by one (fly_shard finds the run)."""
    specs = [run(campaign, i) for runs in shards.values() for i in runs]
    try:
        rows = _flight_rows(campaign, specs, threads, flying)
    except KeyboardInterrupt:
        raise
    except Exception:
        return [(index, fly_shard(campaign, runs, threads)) for index, runs in shards.items()]
    done, at, width = [], 0, len(campaign.allocations)
    for index, runs in shards.items():
        done.append((index, rows[at:at + len(runs) * width]))
        at += len(runs) * width
    return done


def batches(campaign: Campaign, shards: dict[int, range], flights: int) -> list[dict[int, range]]:
    """The shards (index → runs, in order) grouped into as few batches of at most about `flights` flights as
    there can be (never fewer shards than one a batch), their shard counts differing by at most one."""
    items = list(shards.items())
    if not items:
        return []
    total = sum(len(runs) for _, runs in items) * len(campaign.allocations)
    count = min(len(items), max(1, math.ceil(total / max(1, flights))))
    size, extra = divmod(len(items), count)
    groups, at = [], 0
    for n in range(count):
        take = size + (1 if n < extra else 0)
        groups.append(dict(items[at:at + take]))
        at += take
    return groups


#: Seconds between a local worker's looks at whether the campaign process is still there.
PARENT_POLL_S = 0.5


def _worker_start(parent: int | None = None) -> None:
    """A local worker leaves signals to the campaign process (which stops it) and flies without stop handlers; it
    ends itself within PARENT_POLL_S of the campaign process's end, however that ended (a `kill -KILL` leaves the
    pool no chance to stop it, and an orphan would fly its shard to the end for nobody). `parent`: the campaign
    process's id, as it handed it over (a worker that starts after its parent died must not take init for it)."""
    import signal
    import threading

    from hexarotor.engine.stopping import STOP

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for signum in (signal.SIGTERM, signal.SIGHUP):  # a forked worker has its parent's stop handlers: not its own
        signal.signal(signum, signal.SIG_DFL)
    STOP.disabled, STOP.signum = True, None
    parent = os.getppid() if parent is None else parent

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="hexarotor-parent-watch", daemon=True).start()


# The campaign folder ------------------------------------------------------------------------------------------


@dataclass
class Progress:
    """Runs done, runs per second and ETA: a tqdm bar on a terminal, a line every 10 s otherwise."""

    total: int
    done: int = 0
    stream: Any = None

    def __post_init__(self) -> None:
        self.stream = self.stream or sys.stderr
        self.start = time.perf_counter()
        self.last_line = self.start
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, initial=self.done, unit="run", file=self.stream, dynamic_ncols=True)
        self.initial = self.done
        self.level = float(self.done)  # what the bar shows: done, or more while a batch flies

    def add(self, runs: int) -> None:
        """`runs` more are done (written)."""
        self.done += runs
        self.show(self.done)

    def flying(self, runs: float) -> None:
        """The batch in flight has flown the equivalent of `runs` runs (shown, not yet done)."""
        self.show(min(self.done + runs, self.total))

    def show(self, runs: float) -> None:
        """The bar at `runs` (never back: the shards of a batch flown to its end are done one by one), or a line
        if 10 s have passed since the last (or all are done)."""
        self.level = runs = max(runs, self.level)
        shown = int(runs)
        if self.bar is not None:
            if shown != self.bar.n:
                self.bar.update(shown - self.bar.n)
            return
        now = time.perf_counter()
        if now - self.last_line >= 10.0 or self.done == self.total:
            self.last_line = now
            rate = (runs - self.initial) / max(now - self.start, 1e-9)
            eta = (self.total - runs) / rate if rate > 0 else math.inf
            print(f"campaign: {shown}/{self.total} runs ({100 * shown / self.total:.0f} %), "
                  f"{rate:.2f} runs/s, ETA {_duration(eta)}", file=self.stream, flush=True)

    def close(self) -> None:
        """End the bar."""
        if self.bar is not None:
            self.bar.close()


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    minutes, seconds = divmod(int(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m{seconds:02d}s" if hours else f"{minutes}m{seconds:02d}s"


def _write_atomic(path: Path, data: bytes) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_bytes(data)
    os.replace(temporary, path)


#: The Parquet key-value metadata of a shard that says whose it is: the campaign's digest and the runs it holds.
SHARD_IDENTITY = b"hexarotor.shard"


def shard_identity(campaign: Campaign, index: int, campaign_digest: str | None = None) -> dict[str, Any]:
    """What shard `index` of `campaign` is: the campaign's digest (`campaign_digest`, default digest(campaign)), its
    index and its runs [start, stop)."""
    runs = shard_ranges(campaign)[index]
    return {"digest": campaign_digest or digest(campaign), "shard": index, "runs": [runs.start, runs.stop]}


def write_shard(folder: Path, index: int, rows: list[dict[str, Any]], identity: dict[str, Any] | None = None) -> None:
    """One shard as Parquet, written to a temporary file and renamed into place; `identity` (shard_identity) goes
    into the file's metadata, for a resume to check."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows)
    # A column that is null in every row of this shard (no flight crashed, none recovered) is a float column
    # elsewhere: typed so, every shard has one schema and the shards folder reads as one table.
    for i, column in enumerate(table.schema):
        if pa.types.is_null(column.type):
            table = table.set_column(i, pa.field(column.name, pa.float64()), table.column(i).cast(pa.float64()))
    if identity is not None:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               SHARD_IDENTITY: json.dumps(identity).encode()})
    path = folder / SHARDS / f"shard-{index:06d}.parquet"
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, temporary)
    os.replace(temporary, path)


def read_rows(folder: Path) -> "Any":
    """Every flight of a campaign folder as one pyarrow Table, in run then allocation order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    manifest = read_manifest(folder)
    tables = [pq.read_table(folder / SHARDS / f"shard-{i:06d}.parquet") for i in sorted(manifest["done"])]
    if not tables:
        raise CampaignError(f"{folder}: no shard is done yet")
    return pa.concat_tables(tables, promote_options="permissive")


def read_manifest(folder: Path) -> dict[str, Any]:
    """The manifest of a campaign folder."""
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"{folder}: not a campaign folder (no {MANIFEST})") from None
    except (OSError, ValueError) as error:
        raise CampaignError(f"{path}: cannot read: {error}") from None
    needed = {"digest": str, "done": list, "wall_time_s": (int, float), "vehicle_steps": int}
    if not isinstance(manifest, dict) or any(not isinstance(manifest.get(k), t) for k, t in needed.items()):
        raise CampaignError(f"{path}: not a campaign manifest (needs {', '.join(needed)})")
    if not all(isinstance(i, int) and not isinstance(i, bool) for i in manifest["done"]):
        raise CampaignError(f"{path}: done: must be a list of shard numbers")
    return manifest


def write_manifest(folder: Path, manifest: dict[str, Any]) -> None:
    """The manifest, atomically."""
    _write_atomic(folder / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())


def new_manifest(campaign: Campaign, executor: str) -> dict[str, Any]:
    """The manifest of a campaign that has not started."""
    return {
        "campaign": campaign.name, "source": campaign.source, "digest": digest(campaign), "seed": campaign.seed,
        # what `--resume DIR` alone reads back: the file (absolute), the airframe given with --vehicle
        "file": str(Path(campaign.path).resolve()) if campaign.path is not None else campaign.name,
        "vehicle": campaign.vehicle,
        "runs": campaign.runs, "cells": len(campaign.cells), "total_runs": campaign.total_runs,
        "allocations": list(campaign.allocations), "shard_size": campaign.shard_size,
        "shards": len(shard_ranges(campaign)), "done": [], "executor": executor, "wall_time_s": 0.0,
        "vehicle_steps": 0, "complete": False,
        # every file the flights read, by path and content: a resume refuses when one has changed
        "inputs": [pin.to_json() for pin in campaign.inputs],
    }


def _shard_problem(path: Path, identity: dict[str, Any]) -> str | None:
    """Why the shard file at `path` is not the shard `identity` names: missing, damaged, or another campaign's
    (or another shard's) by its metadata; None when it is."""
    import pyarrow.parquet as pq

    try:
        metadata = pq.read_schema(path).metadata or {}
    except FileNotFoundError:
        return "missing"
    except Exception:  # pyarrow raises its own error types for a damaged file
        return "damaged"
    try:
        found = json.loads(metadata[SHARD_IDENTITY])
    except (KeyError, ValueError):
        return "without the identity of its campaign"
    return None if found == identity else "from another campaign or of other runs"


def prepare_folder(campaign: Campaign, out: Path | None, resume: Path | None) -> tuple[Path, dict[str, Any]]:
    """A new folder (never an existing non-empty one) or the folder to resume, checked against the campaign."""
    if resume is not None:
        manifest = read_manifest(resume)
        problem = _resume_problem(manifest, campaign)
        if problem:
            raise CampaignError(f"--resume {resume}: {problem}")
        legacy = "inputs" not in manifest
        (resume / SHARDS).mkdir(exist_ok=True)
        count = len(shard_ranges(campaign))
        problems = {i: "not one of the campaign's shards" if not 0 <= i < count else
                    _shard_problem(resume / SHARDS / f"shard-{i:06d}.parquet",
                                   shard_identity(campaign, i, manifest["digest"]))
                    for i in manifest["done"]}
        damaged = [i for i, problem in problems.items() if problem is not None]
        if legacy and len(set(manifest["done"]) - set(damaged)) < count:
            raise CampaignError(f"--resume {resume}: its manifest is from an earlier hexarotor, which did not record "
                                "what the airframe files its flights read held, so a resume cannot tell whether the "
                                "missing flights would fly the same vehicles; its finished shards stay as they are "
                                "(readable); fly the campaign again into a new folder (--out)")
        if damaged:
            reasons = sorted({problems[i] for i in damaged})
            print(f"campaign: {len(damaged)} shard(s) listed as done are {' or '.join(reasons)} "
                  f"({', '.join(str(i) for i in damaged[:10])}{', …' if len(damaged) > 10 else ''}); "
                  "they are flown again", file=sys.stderr)
            manifest["done"] = [i for i in manifest["done"] if i not in damaged]
            manifest["complete"] = False
        return resume, manifest
    if out is None:
        from hexarotor.io.outputs import safe_folder_name

        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = safe_folder_name(campaign.name)  # one harmless path component, whatever the file's name says
        out = Path("campaigns") / f"{name}-{stamp}"
        n = 1
        while out.exists():
            n += 1
            out = Path("campaigns") / f"{name}-{stamp}-{n}"
    try:
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            if not out.is_dir():
                raise CampaignError(f"--out {out}: is a file; give a new folder (nothing is overwritten)")
            raise CampaignError(f"--out {out}: exists and is not an empty folder; give a new folder (nothing is "
                                "overwritten) or --resume it")
        (out / SHARDS).mkdir(parents=True, exist_ok=True)
        manifest = new_manifest(campaign, "")
        write_manifest(out, manifest)
    except OSError as error:
        raise CampaignError(f"--out {str(out)[:120]}: cannot create: {error.strerror or error}") from None
    return out, manifest


def _resume_problem(manifest: dict[str, Any], campaign: Campaign) -> str | None:
    """Why the campaign in a folder (its manifest) is not `campaign`, in words (None when it is): the runs, or the
    first file its flights read that has changed since it started and what differs in it."""
    recorded = manifest.get("inputs")
    if recorded is None:  # an earlier version's manifest: checked by its own digest
        if manifest["digest"] == legacy_digest(campaign):
            return None
        return ("that folder holds another campaign (or other runs, or a changed file); resume it with the file "
                "and --runs it was started with")
    if "vehicle" in manifest and manifest["vehicle"] != campaign.vehicle:  # the airframe --vehicle named
        started, given = manifest["vehicle"], campaign.vehicle
        if started is None:
            return "its campaign was started without --vehicle: leave --vehicle out"
        return (f"its campaign was started with --vehicle {started}, not "
                f"{'--vehicle ' + given if given is not None else 'without it'}: give the same --vehicle, or leave "
                "it out (the folder remembers it)")
    if manifest["digest"] == digest(campaign):
        return None
    if manifest.get("runs") != campaign.runs:
        return (f"its campaign has {manifest.get('runs')} runs, not {campaign.runs}: give --runs "
                f"{manifest.get('runs')}, or leave FILE and --runs out")
    if not isinstance(recorded, list) or not all(isinstance(r, dict) and isinstance(r.get("role"), str) and
                                                 isinstance(r.get("content"), dict) for r in recorded):
        return f"its {MANIFEST} is damaged (inputs: not a list of pinned files)"
    return changes(recorded, campaign.inputs) or "that folder holds another campaign"


# Executors ------------------------------------------------------------------------------------------------------


class Executor:
    """Runs shards somewhere: submit(ranges) yields (shard index, rows) as they finish; stop() ends it now. An
    executor that flies in this process calls `flying(runs)` during its batches (Progress.flying)."""

    name = "executor"
    flying: Callable[[float], None] | None = None

    def results(self, campaign: Campaign, shards: dict[int, range]) -> Iterable[tuple[int, list]]:
        raise NotImplementedError

    def stop(self) -> None:
        """Abandon the shards in flight."""


class InProcess(Executor):
    """Shards flown in this process: `flights` > 0 groups them into batches of about that many flights (batches),
    each flown as one batch per model on `threads` of MuJoCo's threads; 0 flies one shard at a time."""

    def __init__(self, threads: int = 1, flights: int = 0) -> None:
        self.threads, self.flights = max(1, threads), flights
        self.name = f"this process ({self.threads} thread{'s' if self.threads > 1 else ''})"

    def results(self, campaign, shards):
        if not self.flights:
            for index, runs in shards.items():
                yield index, fly_shard(campaign, runs, self.threads)
            return
        for group in batches(campaign, shards, self.flights):
            yield from fly_shards(campaign, group, self.threads, self.flying)


def worker_start_method() -> str:
    """How local workers start: forked where the system can (they begin with this process's imports, the kernels
    it has loaded and the campaign, at once), else spawned (a fresh interpreter that imports everything: a second
    or two a worker)."""
    import multiprocessing

    return "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


class LocalProcesses(Executor):
    """Worker processes on this machine (forked, or spawned: `start`, default worker_start_method; a spawned one
    compiles nothing new, the kernels are cached), each flying one task at a time on `threads` threads: a shard, or
    with `flights` > 0 a batch of shards of about that many flights (fewer, so that every worker has one).
    Processes are started at the first task, from the thread that flies the campaign (no other thread of ours is
    running then)."""

    def __init__(self, workers: int, threads: int = 1, flights: int = 0, start: str | None = None) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers, self.threads, self.flights = workers, max(1, threads), flights
        self.start = start or worker_start_method()
        self.name = (f"{workers} local worker processes ({self.start}ed)"
                     + (f", {self.threads} threads each" if threads > 1 else ""))
        self.pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(self.start),
                                        initializer=_worker_start, initargs=(os.getpid(),))

    def results(self, campaign, shards):
        import signal
        from concurrent.futures import FIRST_COMPLETED, wait

        from hexarotor.engine.stopping import STOP

        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # spawned workers start with SIGINT ignored
        try:
            groups = [{i: r} for i, r in shards.items()]
            if self.flights:  # batches, but as many as there are workers at least
                total = sum(len(runs) for runs in shards.values()) * len(campaign.allocations)
                groups = batches(campaign, shards, min(self.flights, math.ceil(total / self.workers)))
            pending = {self.pool.submit(fly_shards, campaign, group, self.threads): n for n, group in enumerate(groups)}
        finally:
            signal.signal(signal.SIGINT, previous)
        while pending:
            done, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            if STOP.requested:
                raise KeyboardInterrupt
            for future in done:
                pending.pop(future)
                yield from future.result()

    def stop(self) -> None:
        for process in list(getattr(self.pool, "_processes", {}).values()):
            process.terminate()
        self.pool.shutdown(wait=False, cancel_futures=True)


class ClusterError(RuntimeError):
    """The cluster a campaign flies on stopped flying it (its scheduler went away, say); one line for the user."""


class DaskCluster(Executor):
    """Shards as tasks on a Dask distributed cluster (workers need only the installed package). While it flies,
    distributed's own log stays quiet: a scheduler that goes away is this executor's ClusterError, one line, not
    the client's reconnection tracebacks."""

    def __init__(self, address: Any) -> None:
        import logging

        from distributed import Client

        try:
            self.client = Client(address, timeout="20s")
        except (OSError, ValueError, TypeError) as error:
            raise CampaignError(f"--scheduler {address}: cannot reach a Dask scheduler there "
                                f"({str(error).splitlines()[0] if str(error) else type(error).__name__}); give "
                                "tcp://HOST:PORT of a running `dask scheduler`") from None
        self.address = self.client.scheduler.address
        self.name = f"Dask cluster at {self.address}"
        loggers = [logging.getLogger(name) for name in ("distributed", *logging.root.manager.loggerDict)
                   if name == "distributed" or name.startswith("distributed.")]
        self._levels = [(logger, logger.level) for logger in loggers]
        for logger in loggers:
            logger.setLevel(logging.CRITICAL + 1)

    def results(self, campaign, shards):
        from concurrent.futures import CancelledError

        from distributed import as_completed
        from distributed.comm.core import CommClosedError

        from hexarotor.engine.stopping import STOP

        tag = digest(campaign)[:12]
        futures = {self.client.submit(fly_shard, campaign, list(runs), pure=False,
                                      key=f"shard-{index}-{tag}-{time.time_ns()}"): index
                   for index, runs in shards.items()}
        try:
            for future in as_completed(futures):
                if STOP.requested:
                    raise KeyboardInterrupt
                rows = future.result()
                yield futures[future], rows
        except (CancelledError, CommClosedError) as error:  # (distributed's FutureCancelledError is a CancelledError)
            reason = getattr(error, "reason", None) or (str(error).splitlines() or [type(error).__name__])[0]
            lost = "scheduler-connection-lost" in reason or isinstance(error, CommClosedError)
            raise ClusterError((f"the Dask scheduler at {self.address} went away" if lost else
                                f"the Dask cluster at {self.address} stopped flying the campaign") + f" ({reason})"
                               ) from None

    def stop(self) -> None:
        try:
            self.client.close(timeout=5)
        except Exception:  # a scheduler already gone: nothing left to close
            pass
        finally:
            for logger, level in self._levels:
                logger.setLevel(level)


def fly_campaign(campaign: Campaign, folder: Path, manifest: dict[str, Any], executor: Executor,
                 progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Fly every shard the manifest does not list as done, writing each as it arrives. Returns the manifest."""
    ranges = shard_ranges(campaign)
    done = set(manifest["done"])
    todo = {i: r for i, r in enumerate(ranges) if i not in done}
    manifest["executor"] = executor.name
    if todo:  # how many processes have flown it (the printed wall time and rate are of them all)
        manifest["sessions"] = int(manifest.get("sessions", 0)) + 1
    start = time.perf_counter()
    wall_before = manifest["wall_time_s"]
    substeps = _substeps(campaign)
    campaign_digest = digest(campaign)
    try:
        for index, rows in executor.results(campaign, todo):
            write_shard(folder, index, rows, shard_identity(campaign, index, campaign_digest))
            manifest["done"] = sorted(set(manifest["done"]) | {index})
            manifest["vehicle_steps"] += sum(int(r["steps"]) for r in rows) * substeps
            manifest["wall_time_s"] = wall_before + time.perf_counter() - start
            write_manifest(folder, manifest)
            if progress is not None:
                progress(len(ranges[index]))
    finally:
        executor.stop()
    manifest["complete"] = len(manifest["done"]) == len(ranges)
    manifest["wall_time_s"] = wall_before + time.perf_counter() - start
    if manifest["wall_time_s"] > 0:
        manifest["vehicle_steps_per_s"] = manifest["vehicle_steps"] / manifest["wall_time_s"]
    write_manifest(folder, manifest)
    return manifest


def _substeps(campaign: Campaign) -> int:
    """Physics steps per control step of the base scenario (sweeps of the timing keys are counted as the base)."""
    from hexarotor.scenario.parse import parse_scenario

    base = parse_scenario(campaign.base_text, campaign.source, duration=campaign.duration or None)
    return max(1, round(1.0 / (base.timestep * base.control_rate)))
