"""Command line: `hexarotor run|compare|survival|model|list|bench|campaign`.

Exit codes: 0 ok; 2 bad input, an unusable output path, or a result that could not be written (it is printed
instead); 3 a run diverged or crashed; 130 stopped by Ctrl-C, 143 by SIGTERM, 129 by SIGHUP (summary and recording
kept).
`campaign` and `survival` exit 0 when they are done (diverged flights are results); `campaign` 1 when a worker or
the cluster failed.
"""

import argparse
import math
import os
import re
import sys
import threading
import time
from contextlib import nullcontext
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hexarotor.engine import BatchFlight
from hexarotor.engine.events import MAX_PER_KIND
from hexarotor.engine.metrics import FINAL_WINDOW
from hexarotor.engine.result import RunResult
from hexarotor.engine.stopping import STOP
from hexarotor.errors import OutputWriteError, RecordingError, UsageError
from hexarotor.io.json_text import json_text
from hexarotor.io.number_text import fixed
from hexarotor.io.outputs import (
    Outputs,
    check_output_file,
    input_files,
    plan_outputs,
    refuse_inputs,
    write_json,
    write_text_atomically,
)
from hexarotor.io.summary import run_summary
from hexarotor.plugins.registry import plugins
from hexarotor.scenario.build import build_model_for, build_simulation
from hexarotor.scenario.parse import Scenario, load_scenario, shipped_scenarios
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.airframe import Airframe, load_airframe, shipped_airframes, vehicle_option
from hexarotor.vehicle.effectiveness import WRENCH_ROWS
from hexarotor.vehicle.effectiveness import rank as effectiveness_rank
from hexarotor.vehicle.model import VehicleError, VehicleOverrides, apply_overrides, build_model

if TYPE_CHECKING:
    from hexarotor.io.recording import Recording

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
ALLOCATORS = tuple(plugins("allocation"))
CONTROLLERS = tuple(plugins("controller"))
STOPPED = ("interrupted", "terminated")


#: Rate (Hz) of the recorded plots unless --full-rate: a 30 s compare of three flights at 1 kHz is ≈46 MB at full
#: rate. The 3D stream is at 50 Hz either way.
RECORDED_PLOT_RATE = 100.0
#: Seconds between two progress lines of a flight whose standard error is not a terminal (as `campaign`'s).
PROGRESS_EVERY_S = 10.0
#: Seconds the kernels' warm-up may take before the command says that it is compiling them.
COMPILING_NOTICE_S = 1.0


def _progress(label: str):
    """The flight's progress reporter: a percentage rewritten in place on a terminal; otherwise a line every
    PROGRESS_EVERY_S seconds, the first after that long (a log or a pipe gets lines, not carriage returns)."""
    if sys.stderr.isatty():
        def report(fraction: float) -> None:
            print(f"\r{label}: {fraction:4.0%}", end="", file=sys.stderr, flush=True)

        return report
    start = time.perf_counter()
    last = [start]

    def log(fraction: float) -> None:
        now = time.perf_counter()
        if now - last[0] >= PROGRESS_EVERY_S:
            last[0] = now
            print(f"{label}: {fraction:.0%} flown after {now - start:.0f} s", file=sys.stderr, flush=True)

    return log


def _names(scenarios: list[Scenario]) -> list[str]:
    """What each flight is called in tables and recordings: its allocation, prefixed by its controller when the
    flights do not all share one."""
    if len({s.controller for s in scenarios}) == 1:
        return [s.flown_allocation for s in scenarios]
    return [f"{s.controller}-{s.flown_allocation}" for s in scenarios]


def _fly_batches(simulations: list, sinks: list[list], label: str, announce: bool = False) -> list[RunResult]:
    """Fly the simulations, one batch per log layout, each streaming to its sinks, with a progress line on a
    terminal labelled `label`; their results, in order. `announce`: say on a standard output that is not a
    terminal that the flight began (`run`, `compare`; not `survival --json`, whose output is JSON)."""
    progress = _progress(label)
    results: list[RunResult | None] = [None] * len(simulations)
    if announce and not sys.stdout.isatty():  # a log or a pipe: say that the flight began (`run … | tee`)
        steps = max(s.steps for s in simulations)
        print(f"{label}: flying {len(simulations)} flight{'s' * (len(simulations) > 1)} of up to {steps} control "
              "steps", flush=True)
    try:
        for members in _batches(simulations):
            flown = BatchFlight([simulations[i] for i in members]).run([sinks[i] for i in members], progress)
            for i, result in zip(members, flown, strict=True):
                results[i] = result
    finally:
        if sys.stderr.isatty():
            print("\r" + " " * (len(label) + 7) + "\r", end="", file=sys.stderr)
    return results


def _fly(scenarios: list[Scenario], recording: "Recording | None",
         log: Path | None = None) -> tuple[list[RunResult], list[dict]]:
    """Fly the scenarios as one batch (one vehicle each, recording each into its subtree if asked, the first's
    time series into the Parquet file `log` if given); return their results and JSON summaries, in order."""
    names = _names(scenarios)
    simulations = [build_simulation(scenario) for scenario in scenarios]
    recorders = [recording.run(name, simulation.model, scenario.control_rate, simulation.layout.sensor_columns)
                 for name, scenario, simulation in zip(names, scenarios, simulations, strict=True)] if recording else []
    sinks = [[r] for r in recorders] or [[] for _ in scenarios]
    series = None
    if log is not None:
        from hexarotor.io.timeseries import TimeSeriesLog

        series = TimeSeriesLog(log, simulations[0].vehicle.rotor_count, _log_metadata(scenarios[0]),
                               simulations[0].layout.sensor_columns)
        for partial in series.removed_partials:
            print(f"hexarotor: removed {partial}, the partial log of an earlier run that was killed", file=sys.stderr)
        sinks[0].append(series)
    try:
        results = _fly_batches(simulations, sinks, f"{scenarios[0].name} / {', '.join(names)}", announce=True)
    except BaseException as error:
        for recorder in recorders:
            recorder.fail(error)
        if series is not None:
            series.discard()
        raise
    if series is not None:
        series.close()
    summaries = [run_summary(scenario, result, simulation)
                 for scenario, result, simulation in zip(scenarios, results, simulations, strict=True)]
    for recorder, summary in zip(recorders, summaries, strict=False):  # no recorders without a recording
        recorder.finish(summary)
    return results, summaries


def _log_metadata(scenario: Scenario) -> dict[str, str]:
    """What a time-series log says about its flight."""
    return {"scenario": scenario.name, "source": str(scenario.source), "airframe": scenario.airframe.name,
            "controller": scenario.controller, "allocation": scenario.flown_allocation, "seed": str(scenario.seed),
            "control_rate_hz": repr(scenario.control_rate)}


def _log_path(args: argparse.Namespace, scenario: Scenario) -> Path | None:
    """The checked --log file: a new .parquet file in an existing folder (an existing one only with --force),
    never a file the run reads."""
    if getattr(args, "log", None) is None:
        return None
    if not args.log:
        raise UsageError("--log: an empty name; give FILE.parquet")
    if not args.log.endswith(".parquet"):
        raise UsageError(f"--log: {args.log} must end in .parquet (the time-series log is a Parquet file)")
    path = check_output_file(args.log, "--log", args.force)
    refuse_inputs(path, "--log", input_files(scenario))
    for option in (args.summary, getattr(args, "rrd", None)):
        if option is not None and Path(option).resolve() == path.resolve():
            raise UsageError(f"--log: {args.log} is also the path of another output; give each its own")
    return path


def _recording(scenario: Scenario, allocations: list[str], outputs: Outputs,
               full_rate: bool = False) -> "Recording | None":
    if not outputs.records:
        return None
    # Rerun logs its own connection errors to stderr; the one-line message after the flight says what failed.
    os.environ.setdefault("RUST_LOG", "off")
    from hexarotor.io.recording import Recording  # rerun costs ≈0.5 s to import: only when recording

    return Recording(scenario, allocations, path=outputs.recording, spawn=outputs.spawn, connect=outputs.connect,
                     plot_rate=None if full_rate else RECORDED_PLOT_RATE)


def _mm(value: float | None) -> str:
    return _number(value, "{:.3f}", 1e3)


def _number(value: float | None, form: str, scale: float = 1.0) -> str:
    return "—" if value is None else form.format(value * scale)


TABLE_ROWS = (
    ("status", lambda s: s["status"]),
    ("position RMS [mm]", lambda s: _mm(s["metrics"]["position_rms_m"])),
    ("post-fault RMS [mm]", lambda s: _mm(s["metrics"]["post_fault_position_rms_m"])),
    ("post-fault max [mm]", lambda s: _mm(s["metrics"]["post_fault_position_max_m"])),
    ("post-fault RMS x/y/z [mm]", lambda s: "—" if s["metrics"]["post_fault_axis_rms_m"] is None
        else "/".join(f"{v * 1e3:.2f}" for v in s["metrics"]["post_fault_axis_rms_m"])),
    # (a flight shorter than the window has no "last 5 s": its whole-flight RMS is the row above)
    ("last 5 s RMS [mm]", lambda s: _mm(s["metrics"]["final_position_rms_m"])
        if s["simulated_s"] >= FINAL_WINDOW - 1e-9 else "—"),
    ("attitude RMS [deg]", lambda s: _number(s["metrics"]["attitude_rms_deg"], "{:.4f}")),
    ("attitude angle RMS [deg]", lambda s: _number(s["metrics"]["attitude_angle_rms_deg"], "{:.4f}")),
    ("max thrust command [N]", lambda s: _number(s["metrics"]["max_thrust_n"], "{:.2f}")),
    ("saturated steps [%]", lambda s: _number(s["metrics"]["saturated_fraction"], "{:.2f}", 100.0)),
    ("effectiveness estimate", lambda s: " ".join("—" if v is None else f"{v:.2f}"
        for v in s["metrics"]["effectiveness_estimate"])),
    ("wall time [s]", lambda s: f"{s['wall_time_s']:.2f}"),
)


def _table(summaries: list[dict], names: list[str]) -> str:
    header = ["", *names]
    rows = [header] + [[label, *(cell(s) for s in summaries)] for label, cell in TABLE_ROWS]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def _events_text(summary: dict) -> str:
    shown = [e for e in summary["events"] if e["kind"] not in ("run_start", "run_end")]
    lines = [f"  t = {e['time_s']:8.3f} s  {e['kind']}: {e['message']}" for e in shown[:20]]
    hidden = len(shown) - len(lines) + sum(summary.get("events_omitted", {}).values())
    if hidden:
        lines.append(f"  … and {hidden} more (every event is in the recording; the summary keeps the first "
                     f"{MAX_PER_KIND} of each kind)")
    return "\n".join(lines)


def _batches(simulations: list) -> list[list[int]]:
    """The flights' indices, one batch per log layout: controllers with other error columns cannot share one."""
    groups: dict[tuple, list[int]] = {}
    for i, simulation in enumerate(simulations):
        groups.setdefault(simulation.layout.error_fields, []).append(i)
    return list(groups.values())


def _warm_up(scenarios: list[Scenario]) -> float:
    """Compile (or load from the cache) the batches' step kernels by flying the same batches for two control steps,
    so that the wall times reported afterwards are the flights' own. Returns seconds taken."""
    start = time.perf_counter()
    short = [build_simulation(s.with_duration(2.0 / s.control_rate)) for s in scenarios]
    for members in _batches(short):
        BatchFlight([short[i] for i in members]).run()
    return time.perf_counter() - start


def _compiling_notice() -> None:
    """Said when the kernels' warm-up takes long: numba is compiling them (on standard output: standard error is
    for what went wrong)."""
    from hexarotor.engine.codegen import kernel_cache_folder

    print(f"compiling the flight kernels (the first run of this combination of plug-ins only; they are then loaded "
          f"from {kernel_cache_folder()}, which XDG_CACHE_HOME moves)…", flush=True)


def _flight_plan(args: argparse.Namespace, scenarios: list[Scenario], folder_name: str) -> tuple[Outputs, float]:
    """Everything checked before a flight: the vehicle, the output paths, the kernels. Returns the outputs (the run
    folder is created here, once nothing can fail any more) and the start-up time."""
    build_model_for(scenarios[0])  # a vehicle MuJoCo refuses or that is not fully actuated: exit 2, no folder
    plan = plan_outputs(summary=args.summary, rrd=args.rrd, no_record=args.no_record, spawn=args.spawn,
                        connect=args.connect, force=args.force, name=folder_name,
                        inputs=[item for scenario in scenarios[:1] for item in input_files(scenario)])
    notice = threading.Timer(COMPILING_NOTICE_S, _compiling_notice)
    notice.daemon = True
    notice.start()
    try:
        startup = _warm_up(scenarios)
    finally:
        notice.cancel()
    STOP.finishing = False  # the warm-up flights ended, not the real ones: a second signal must still act
    if STOP.requested:
        raise KeyboardInterrupt
    return plan.create(), startup


def _report(outputs: Outputs, document: dict, scenario: Scenario, table: str, startup: float, events: str) -> int:
    """Write the summary, then print the result; if the summary cannot be written, print it instead.
    Returns EXIT_BAD_INPUT when the summary could not be written, else EXIT_OK."""
    failure = None
    try:
        write_json(outputs.summary, document)
    except OutputWriteError as error:
        failure = error
    print(f"{scenario.name}: {scenario.description}".rstrip(": "))
    print(table)
    if events:
        print("events:\n" + events)
    print(f"start-up (numba kernels compiled or loaded): {startup:.2f} s, not included in the wall times")
    if failure is not None:
        print(_one_line(f"hexarotor: {failure}; the summary follows on standard output"), file=sys.stderr)
        print(json_text(document))
    else:
        print(f"summary: {outputs.summary}")
    if outputs.recording is not None:
        from hexarotor.io.recording import viewer_executable

        viewer = viewer_executable() or "rerun"
        print(f"recording: {outputs.recording}  (open it with: {viewer} {outputs.recording})")
    return EXIT_OK if failure is None else EXIT_BAD_INPUT


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _prepare(args)
    build_model_for(scenario)  # a vehicle MuJoCo refuses: its own error before any output option's
    log = _log_path(args, scenario)
    outputs, startup = _flight_plan(args, [scenario], scenario.name)
    # The summary is written and shown before the recording closes: a viewer that cannot be reached must not
    # cost the user the run.
    with _recording(scenario, [scenario.flown_allocation], outputs, args.full_rate) or nullcontext() as recording:
        (result,), (summary,) = _fly([scenario], recording, log)
        written = _report(outputs, summary, scenario, _table([summary], _names([scenario])), startup,
                          _events_text(summary))
        if log is not None:
            print(f"time-series log: {log} ({result.steps} rows)")
    return _exit_code([result]) or written


def _listed(option: str, text: str, allowed: tuple[str, ...]) -> list[str]:
    """A comma-separated list of plug-in names, each allowed and given once."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if names and len(names) < len(text.split(",")):
        raise UsageError(f"{option}: an empty entry in {text!r} (a comma too many?)")
    unknown = [n for n in names if n not in allowed]
    repeated = sorted({n for n in names if names.count(n) > 1})
    choices = f"a comma-separated list of {', '.join(allowed)}"
    if not names:
        raise UsageError(f"{option}: empty; give {choices}")
    if unknown or repeated:
        problem = f"unknown {', '.join(unknown)}" if unknown else f"{', '.join(repeated)} listed twice"
        raise UsageError(f"{option}: {problem} (allowed: {choices})")
    return names


def cmd_compare(args: argparse.Namespace) -> int:
    allocations = _listed("--allocations", args.allocations, ALLOCATORS)
    scenario = _prepare(args)
    controllers = ([scenario.controller] if args.controllers is None
                   else _listed("--controllers", args.controllers, CONTROLLERS))
    variants = [scenario.with_controller(c).with_allocation(a) for c in controllers for a in allocations]
    names = _names(variants)
    outputs, startup = _flight_plan(args, variants, scenario.name + "-compare")
    with _recording(scenario, names, outputs, args.full_rate) or nullcontext() as recording:
        results, summaries = _fly(variants, recording)  # one batch: a vehicle per variant, in lockstep
        written = _report(outputs, {"scenario": scenario.name, "runs": summaries}, scenario,
                          _table(summaries, names), startup, "")
    return _exit_code(results) or written


def cmd_survival(args: argparse.Namespace) -> int:
    from hexarotor.campaign import survival

    allocations = _listed("--allocations", args.allocations, ALLOCATORS)
    scenario = _prepare(args)
    problem = survival.check_variation(scenario, args.flights, args.vary, args.start_step)
    if problem:
        raise UsageError(problem)
    try:
        variants = [survival.variant(scenario.with_allocation(a), k, args.vary, args.start_step)
                    for a in allocations for k in range(args.flights)]
    except ValueError as error:  # a shifted fault its own checks refuse (floating point at a contrived end)
        raise UsageError(f"--start-step: a shifted fault is refused: {error}") from None
    model = build_model_for(scenario)  # the variants differ in faults and seed only: one model for all
    simulations = [build_simulation(v, model) for v in variants]
    flown = _fly_batches(simulations, [[] for _ in simulations], f"{scenario.name}: {len(variants)} flights")
    statuses = [result.status for result in flown]
    results = survival.tally(allocations, statuses, args.flights)
    stopped = STOP.requested or any(s in STOPPED for s in statuses)
    if args.json:
        print(json_text({
            "scenario": scenario.name, "vary": args.vary, "flights_per_allocation": args.flights,
            "start_step_s": args.start_step if args.vary == "starts" else None, "stopped": stopped,
            "variants": [survival.describe(v, args.vary) for v in variants[:args.flights]],
            "allocations": [r.to_json() for r in results]}))
    else:
        if args.vary == "starts":
            how = f"fault starts shifted by 0-{(args.flights - 1) * args.start_step * 1e3:.1f} ms"
        else:
            how = "another seed each, variant 0 the scenario's own"
        print(f"{scenario.name}: {args.flights} flight{'s' * (args.flights > 1)} per allocation, {how}\n")
        print(survival.table(results))
    if stopped:
        print(f"hexarotor: {STOP.reason}: the table counts only the flights that ended", file=sys.stderr)
        return STOP.exit_code
    return EXIT_OK


def _prepare(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario, duration=args.duration, vehicle=getattr(args, "vehicle", None))
    allocation = getattr(args, "allocation", None)
    if allocation is not None:
        scenario = scenario.with_allocation(allocation)
    controller = getattr(args, "controller", None)
    if controller is not None:
        scenario = scenario.with_controller(controller)
    return scenario


def _exit_code(results: list[RunResult]) -> int:
    if STOP.requested or any(r.status in STOPPED for r in results):
        return STOP.exit_code
    return EXIT_DIVERGED if any(r.diverged or r.crashed for r in results) else EXIT_OK


MODEL_OPTIONS = {"tilt_deg": "--tilt-deg", "arm_length": "--arm-length"}
MAX_REPEATS = 1000


def _px4_report(path: str, vehicle) -> dict:
    """The PX4 stack's mixer geometry for this vehicle and every parameter it reads, with its source (`path`: a
    .params file or ULog, "" for PX4 v1.12.3's defaults)."""
    from hexarotor.controllers.px4.plugin_objects import STACK_PARAMETERS, vehicle_geometry
    from hexarotor.px4.parameters import Px4Parameters, read_parameters

    parameters = read_parameters(path) if path else Px4Parameters("PX4 v1.12.3 defaults", {})
    parameters.table(STACK_PARAMETERS)
    return {"mixer_geometry": vehicle_geometry(vehicle.allocation_matrix), "parameters": parameters.provenance()}


def cmd_model(args: argparse.Namespace) -> int:
    # scipy: loaded only for this command
    from hexarotor.faults.feasibility import effectiveness_floor, level_hover_after_loss, rotor_loss_hover
    from hexarotor.vehicle.controllability import FLAT_AXES, controllability

    if args.no_scene and args.mjcf is None:
        raise UsageError("--no-scene: only with --mjcf FILE")
    if args.pairs and args.mjcf is not None:
        raise UsageError("--pairs: only with the report (not with --mjcf)")
    if args.mjcf is not None and args.json:
        raise UsageError("--mjcf and --json: give one (--mjcf writes the MJCF and prints its path)")
    if args.axes is not None and args.mjcf is not None:
        raise UsageError("--axes: only with the report (not with --mjcf)")
    axes = None if args.axes is None else tuple(sorted(WRENCH_ROWS.index(a)
                                                       for a in _listed("--axes", args.axes, WRENCH_ROWS)))
    airframe = _airframe(args.vehicle)
    try:
        overrides = VehicleOverrides(tilt_deg=args.tilt_deg, arm_length=args.arm_length)
        flown = apply_overrides(airframe, overrides)
        model = build_model(VehicleOverrides(), flown)
        vehicle = read_vehicle(model)
    except VehicleError as error:
        raise UsageError(f"{MODEL_OPTIONS.get(error.key, 'vehicle')}: {error.reason}") from None
    if args.mjcf is not None:
        return _write_mjcf(args, flown)
    if args.pairs and vehicle.rotor_count < 2:
        raise UsageError(f"--pairs: {airframe.name} has {vehicle.rotor_count} rotor; a pair needs at least 2")
    rank = effectiveness_rank(vehicle.allocation_matrix)
    problem = vehicle.actuation_problem()
    matrix = vehicle.allocation_matrix
    condition = float(np.linalg.cond(matrix[list(vehicle.actuated_axes)]))  # on the actuated rows
    weight = vehicle.mass * vehicle.gravity
    full = vehicle.fully_actuated
    control = controllability(matrix, weight, vehicle.thrust_min, vehicle.thrust_max, pairs=args.pairs, axes=axes)
    # A fully actuated six-rotor vehicle that loses a rotor can only fly as a flat one: its ACAI on Fz Mx My Mz.
    flat = (controllability(matrix, weight, vehicle.thrust_min, vehicle.thrust_max, axes=FLAT_AXES)
            if full and axes is None else None)
    report = {
        "airframe": airframe.name,
        "source": airframe.source,
        "rotor_count": vehicle.rotor_count,
        "B_rows": list(WRENCH_ROWS),
        "B": matrix.tolist(),
        "rank": rank,
        "actuated_axes": control["actuated_axes"],
        "flat": vehicle.flat,
        "fully_actuated": full,
        "actuation_problem": problem,
        "condition_number": condition,
        "condition_number_normalized": vehicle.normalised_condition_number(),
        "hover_thrust_n": vehicle.hover_thrust().tolist(),
        "motors": _motors(vehicle),
        "landing_gear": _landing_gear(vehicle),
        # Six rotors: the closed form (B⁻¹W_hover)ᵢ / T_max; more: the LP, since the others may make up for one.
        "effectiveness_floor": (vehicle.effectiveness_floor() if vehicle.rotor_count == 6 or not full
                                else effectiveness_floor(matrix, weight, vehicle.thrust_min,
                                                         vehicle.thrust_max)).tolist(),
        "mass_kg": vehicle.mass,
        "min_thrust_n": vehicle.thrust_min.tolist(),
        "max_thrust_n": vehicle.thrust_max.tolist(),
        "acai_rows": control["acai_rows"],
        "acai": control["acai"],
        "acai_rotor_loss": control["acai_rotor_loss"],
        **({"acai_rotor_pair_loss": control["acai_rotor_pair_loss"]} if args.pairs else {}),
        "acai_flat": None if flat is None else {k: flat[k] for k in ("acai_rows", "acai", "acai_rotor_loss")},
        "single_rotor_loss": [asdict(r) for r in rotor_loss_hover(
            matrix, weight, vehicle.thrust_min, vehicle.thrust_max)]
        if full and vehicle.rotor_count == 6 else None,
        "level_hover_after_loss": [asdict(r) for r in level_hover_after_loss(
            matrix, weight, vehicle.thrust_min, vehicle.thrust_max)]
        if full else None,
    }
    if args.px4 is not None:
        report["px4"] = _px4_report(args.px4, vehicle)
    if args.json:
        print(json_text(report))
        return EXIT_OK
    print(f"airframe {airframe.name} ({airframe.source}): {vehicle.rotor_count} rotors, {vehicle.mass:g} kg")
    with np.printoptions(precision=5, suppress=True, linewidth=120):
        print(f"allocation matrix B (rows Fx Fy Fz Mx My Mz, body frame; columns rotors 1-{vehicle.rotor_count}; N "
              "and N·m per N):")
        print(matrix)
    kind = "fully actuated" if full else ("flat: under-actuated, no lateral force" if vehicle.flat else "")
    print(f"rank {rank}, actuated axes {' '.join(control['actuated_axes'])}"
          + (f": {problem}" if problem else f" ({kind})"))
    print(f"condition number{'' if full else ' of the actuated rows'}: {condition:.4f} (with moments per arm length: "
          f"{report['condition_number_normalized']:.4f})")
    print("hover thrust [N]: " + " ".join(f"{v:.4f}" for v in report["hover_thrust_n"]))
    print(_motors_text(report["motors"]))
    print(_landing_gear_text(report["landing_gear"]))
    print("effectiveness floor (single-rotor fault, hover): "
          + " ".join(f"{v:.3f}" if 0.0 <= v <= 1.0 else "none" for v in report["effectiveness_floor"])
          + ("  (none: the rotor cannot give its share of hover even healthy)"
             if any(not 0.0 <= v <= 1.0 for v in report["effectiveness_floor"]) else ""))
    _print_acai(report)
    hover = np.asarray(report["hover_thrust_n"])
    if np.any(hover > vehicle.thrust_max) or np.any(hover < vehicle.thrust_min):
        print("note: even the healthy vehicle cannot hover level: its hover thrust is outside the rotors' range, so "
              "the floor above is meaningless (beyond 1, or below 0 where a rotor would have to pull) and the table "
              "below is academic")
    if args.px4 is not None:
        px4 = report["px4"]
        print(f"PX4 v1.12.3 stack (`[controller] type = \"px4\"`): mixer geometry "
              f"{px4['mixer_geometry'] or 'none (this airframe does not fly a PX4 mixer)'}; the parameters it reads:")
        for name, used in px4["parameters"].items():
            print(f"  {name:18s} {used['value']:<10g} {used['from']}")
    if not full:
        if problem is None:
            print("(flat: level hover after a rotor loss is what the ACAI above says; the tables of static hover with "
                  "a tilted body need a fully actuated vehicle)")
        else:
            print("(the table of static hover after a rotor loss needs a fully actuated vehicle)")
        return EXIT_OK
    if vehicle.rotor_count != 6:
        print("level hover (zero moment, yaw kept) after the total loss of one rotor, by the others alone:")
        print("  lost  feasible  margin of the others [N]")
        for r in report["level_hover_after_loss"]:
            feasible = ("at 0 N" if abs(r["margin_n"]) <= 1e-6 else "yes") if r["feasible"] else "no"
            print(f"  {r['rotor']:>4}  {feasible:>8}  {fixed(r['margin_n'], '>24.3f')}")
        print("  (\"at 0 N\": only on the boundary, with another rotor idle: no margin to steer)")
        return EXIT_OK
    print("static hover after the total loss of one rotor (zero moment; yaw attitude free):")
    print("  lost  feasible  idle  roll [deg]  pitch [deg]  margin of the others [N]   level, yaw given up: "
          "margin [N], yaw moment left [N·m]")
    for r in report["single_rotor_loss"]:
        idle = ",".join(str(i) for i in r["idle_rotors"]) or "-"
        feasible = "at 0 N" if r["feasible"] and r["idle_rotors"] else ("yes" if r["feasible"] else "no")
        print(f"  {r['rotor']:>4}  {feasible:>8}  {idle:>4}  {fixed(r['roll_deg'], '>10.1f')}  "
              f"{fixed(r['pitch_deg'], '>11.1f')}  {fixed(r['working_margin_n'], '>24.2f')}   "
              f"{fixed(r['level_margin_n'], '>30.2f')}, {fixed(r['level_yaw_moment_nm'], '+.2f')}")
    print("  (\"at 0 N\": possible only with the idle rotor off, on the boundary of its range: no margin to steer)")
    return EXIT_OK


def _print_acai(report: dict) -> None:
    """The ACAI lines of `model`'s text report."""
    if report["acai"] is None:
        print("ACAI: not defined (unlimited thrust: the attainable set is unbounded)")
        return
    rows = " ".join(report["acai_rows"])
    print(f"ACAI (Du et al. 2015; distance from hover to the edge of the attainable wrenches on {rows}, N and N·m; "
          f"> 0: controllable at hover with yaw held): {report['acai']:.4f}")
    idle = [a for a in report["acai_rows"] if a not in report.get("actuated_axes", report["acai_rows"])]
    if idle:
        print(f"  ({' '.join(idle)} {'is' if len(idle) == 1 else 'are'} not actuated: no rotor acts on "
              f"{'it' if len(idle) == 1 else 'them'}, so hover is on the edge of the attainable set and the ACAI "
              "is at most 0)")
    losses = report["acai_rotor_loss"]
    print("  after the total loss of rotor  " + "  ".join(f"{i:>7}" for i in range(1, len(losses) + 1)))
    print("                                 " + "  ".join(fixed(v, ">7.4f") for v in losses))
    if "acai_rotor_pair_loss" in report:
        survivable = [p for p in report["acai_rotor_pair_loss"] if p["acai"] > 0]
        print(f"  after the loss of two rotors: {len(survivable)} of {len(report['acai_rotor_pair_loss'])} pairs keep "
              "ACAI > 0" + (": " + ", ".join(f"{a}+{b} ({p['acai']:.3f})" for p in survivable
                                             for a, b in [p["rotors"]]) if survivable else ""))
    flat = report.get("acai_flat")
    if flat is not None:
        print(f"ACAI on {' '.join(flat['acai_rows'])} (flown as a flat vehicle with yaw held: what is left when a "
              f"loss leaves fewer than six rotors; --axes for other axes): {flat['acai']:.4f}")
        print("  after the total loss of rotor  " + "  ".join(f"{i:>7}" for i in range(1, len(losses) + 1)))
        print("                                 " + "  ".join(fixed(v, ">7.4f") for v in flat["acai_rotor_loss"]))


def _airframe(vehicle: str | None) -> Airframe:
    """The airframe --vehicle names (a shipped name or a file, relative to the working folder; default: the
    thesis hexarotor)."""
    return load_airframe() if vehicle is None else vehicle_option(vehicle)


def _motors(vehicle) -> dict:
    """The motor models of a vehicle's rotors, for `model`'s report (SI; per rotor)."""
    physics = vehicle.rotor_physics
    needed = vehicle.hover_thrust()
    hover = np.clip(needed, vehicle.thrust_min, vehicle.thrust_max)
    speed = physics.speed_rotors
    reachable = (needed >= vehicle.thrust_min - 1e-9) & (needed <= vehicle.thrust_max + 1e-9)
    return {
        "motor": ["speed" if s else "thrust_lag" for s in speed],
        "time_constant_up_s": physics.time_constant_up.tolist(),
        "time_constant_down_s": physics.time_constant_down.tolist(),
        "thrust_coefficient": [float(k) if s else None for k, s in zip(physics.thrust_coefficient, speed, strict=True)],
        "speed_min_rad_s": [float(w) if s else None for w, s in zip(physics.speed_min, speed, strict=True)],
        "speed_max_rad_s": [float(w) if s else None for w, s in zip(physics.speed_max, speed, strict=True)],
        # None where the rotor cannot give its share of hover (beyond its range: the speed would be a clipped one)
        "hover_speed_rad_s": [None if math.isnan(w) or not ok else float(w)
                              for w, ok in zip(physics.speed_of_thrust(hover), reachable, strict=True)],
        "hover_thrust_needed_n": needed.tolist(),
        "thrust_max_n": vehicle.thrust_max.tolist(),
        "terms": [name for name, on in (
            ("rotor drag", np.any(speed & (physics.rotor_drag_coefficient > 0))),
            ("rolling moment", np.any(speed & (physics.rolling_moment_coefficient > 0))),
            ("rotor inertia", np.any(speed & (physics.rotor_inertia > 0))),
            ("body drag", np.any(physics.drag_linear) or np.any(physics.drag_quadratic)),
            ("ground effect", physics.ground_effect), ("battery", physics.battery_energy > 0.0)) if on],
    }


def _landing_gear(vehicle) -> dict | None:
    """The landing gear for `model`'s report (m, m/s, deg; body frame); None without one."""
    gear = vehicle.landing_gear
    if gear is None:
        return None
    return {"feet_m": gear.feet.tolist(), "foot_radius_m": gear.foot_radius,
            "standing_height_m": gear.standing_height(), "impact_speed_max_m_s": gear.impact_speed_max,
            "impact_tilt_max_deg": math.degrees(gear.impact_tilt_max)}


def _landing_gear_text(gear: dict | None) -> str:
    """One line on the landing gear."""
    if gear is None:
        return "landing gear: none (the vehicle flies through the floor)"
    low = min(foot[2] for foot in gear["feet_m"])
    return (f"landing gear: {len(gear['feet_m'])} feet {-low:.3f} m below the centre of mass (radius "
            f"{gear['foot_radius_m']:.4f} m; it stands {gear['standing_height_m']:.3f} m high); survives touchdowns up "
            f"to {gear['impact_speed_max_m_s']:g} m/s and {gear['impact_tilt_max_deg']:.1f}° of tilt")


def _motors_text(motors: dict) -> str:
    """One line on the motors (the rotors share a model in every shipped airframe; else rotor 1's, with a note)."""
    kind = motors["motor"][0]
    mixed = len(set(motors["motor"])) > 1
    if kind == "speed":
        hover_speed = motors["hover_speed_rad_s"][0]
        hover = (f"hover at {hover_speed:.1f} rad/s" if hover_speed is not None else
                 f"cannot hover: it needs {motors['hover_thrust_needed_n'][0]:.4g} N, more than the "
                 f"{motors['thrust_max_n'][0]:.4g} N its speed_max gives")
        line = (f"motors: rotor speed, k_T {motors['thrust_coefficient'][0]:.6g} N/(rad/s)², τ up "
                f"{motors['time_constant_up_s'][0] * 1e3:g} ms, τ down {motors['time_constant_down_s'][0] * 1e3:g} "
                f"ms, {motors['speed_min_rad_s'][0]:g}–{motors['speed_max_rad_s'][0]:g} rad/s; {hover}")
    else:
        tau = motors["time_constant_up_s"][0]
        line = f"motors: thrust lag τ {tau * 1e3:g} ms" if tau > 0 else "motors: ideal (no lag)"
    terms = ", ".join(motors["terms"]) or "none"
    return line + (" (rotor 1; the rotors differ)" if mixed else "") + f"; aerodynamics: {terms}"


def _write_mjcf(args: argparse.Namespace, airframe: Airframe) -> int:
    """`model --mjcf FILE`: the airframe's scene MJCF (or the vehicle alone with --no-scene), never over a file
    that exists unless --force."""
    from hexarotor.vehicle.builder import mjcf_text, scene_spec, vehicle_spec

    path = Path(args.mjcf)
    if path.is_dir():
        raise UsageError(f"--mjcf: {args.mjcf} is a folder; give a file name")
    if path.exists() and not args.force:
        raise UsageError(f"--mjcf: {args.mjcf} exists; add --force to replace it")
    if airframe.source and Path(airframe.source).is_file():
        refuse_inputs(path, "--mjcf", [("the airframe file", Path(airframe.source))])
    spec, what = (vehicle_spec(airframe), "vehicle") if args.no_scene else (scene_spec(airframe), "scene")
    text = mjcf_text(spec, airframe, what)
    try:
        write_text_atomically(path, text)
    except OSError as error:
        raise UsageError(f"--mjcf: cannot write {args.mjcf}: {error.strerror or error}") from None
    print(f"{what} MJCF of {airframe.name} ({airframe.rotor_count} rotors): {path}  (open it with: python -m "
          f"mujoco.viewer --mjcf {path})")
    return EXIT_OK


def cmd_list(args: argparse.Namespace) -> int:
    from hexarotor.campaign.load import load_campaign
    from hexarotor.scenario.parse import SCENARIOS_DIR

    scenarios = shipped_scenarios()
    airframes = shipped_airframes()
    campaigns = sorted(p.stem for p in (SCENARIOS_DIR / "campaigns").glob("*.toml"))
    width = max(len(n) for n in (*scenarios, *airframes, *campaigns))
    print("scenarios (hexarotor run NAME):")
    for name, path in scenarios.items():
        try:
            description = load_scenario(str(path)).description
        except ScenarioError as error:
            description = f"(invalid: {error})"
        print(f"  {name.ljust(width)}  {description}")
    print("\ncampaigns (hexarotor campaign NAME):")
    for name in campaigns:
        try:
            campaign = load_campaign(name)
            description = (f"{campaign.total_runs} runs × {len(campaign.allocations)} allocations: "
                           f"{campaign.description}")
        except ScenarioError as error:
            description = f"(invalid: {error})"
        print(f"  {name.ljust(width)}  {description}")
    print("\nairframes (--vehicle NAME, or [vehicle] airframe = \"NAME\" in a scenario):")
    for name in airframes:
        try:
            airframe = load_airframe(name)
            description = f"{airframe.rotor_count} rotors, {airframe.mass:g} kg: {airframe.description}"
        except ScenarioError as error:
            description = f"(invalid: {error})"
        print(f"  {name.ljust(width)}  {description}")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from hexarotor.engine.benchmark import benchmark

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration: must be a positive number of seconds, got {args.duration:g}")
    if not 1 <= args.repeats <= MAX_REPEATS:
        raise UsageError(f"--repeats: must be 1 to {MAX_REPEATS}, got {args.repeats}")
    if not 0 <= args.batch_size <= 100_000:
        raise UsageError(f"--batch-size: must be 0 (no batch figures) to 100000, got {args.batch_size}")
    if args.batch_threads is not None and not 1 <= args.batch_threads <= 1024:
        raise UsageError(f"--batch-threads: must be 1 to 1024, got {args.batch_threads}")
    scenario = args.scenario or ("circle" if args.vehicle else "circle_fault")
    # a named scenario flies its own allocation; the default ones the adaptive law (as the figures in the README)
    allocation = args.allocation or (None if args.scenario else "adaptive")
    result = benchmark(scenario, allocation, args.duration, args.repeats, recording=not args.no_record,
                       batch_size=args.batch_size, batch_threads=args.batch_threads, vehicle=args.vehicle)
    if args.json:
        print(json_text(result.to_json()))
    else:
        print(f"scenario {result.scenario} ({result.allocation}) on {result.airframe} ({result.rotor_count} rotors), "
              f"{result.physics_steps} physics steps, best of {result.repeats}")
        print(f"raw_step_us          {result.raw_step_us:.2f}")
        print(f"closed_loop_step_us  {result.closed_loop_step_us:.2f}")
        print(f"throughput_ratio     {result.throughput_ratio:.3f}")
        if result.recording_overhead is not None:
            print(f"recorded_step_us     {result.recorded_step_us:.2f}")
            print(f"recording_overhead   {result.recording_overhead:.1%}")
            print(f"recording size       {result.recording_mb_per_sim_minute:.1f} MB per simulated minute")
        if result.batch_size:
            print(f"batch                {result.batch_size} vehicles on {result.batch_threads} thread(s)")
            print(f"batch_raw_vehicle_step_us  {result.batch_raw_vehicle_step_us:.2f}")
            print(f"batch_vehicle_step_us      {result.batch_vehicle_step_us:.2f}")
            print(f"batch_ratio                {result.batch_ratio:.3f}")
    return EXIT_OK


def _vehicle_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", metavar="NAME|PATH",
                        help="fly this airframe instead of the scenario's: a shipped one (`hexarotor list`) or an "
                             "airframe file (models/README.md; default: the scenario's own)")


def _recording_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rrd", help="where to write the Rerun recording (default: beside the summary)")
    parser.add_argument("--no-record", action="store_true", help="write no recording")
    parser.add_argument("--spawn", action="store_true", help="stream to a new Rerun viewer instead of a file")
    parser.add_argument("--connect", metavar="ADDR",
                        help="stream to a running viewer (rerun+http://HOST:PORT/proxy; default: none)")
    parser.add_argument("--full-rate", action="store_true",
                        help=f"record the plots at every control step (default: {RECORDED_PLOT_RATE:g} Hz, about a "
                             "tenth of the size at 1 kHz; the --log time series always has every step)")
    parser.add_argument("--force", action="store_true", help="replace existing --summary / --rrd / --log files")


#: What argparse takes for a negative number (its own matcher knows neither exponents nor inf): such a word after
#: an option is the option's value (`--tilt-deg -1e-3`), never an option of its own.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse with the project's error style: one line, `hexarotor: …`, exit code 2 (usage is in --help); no
    silent abbreviations (`--dur` is not `--duration`), and negative numbers as values."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> None:
        command = self.prog.removeprefix("hexarotor").strip()
        where = f"{command}: " if command else ""
        raise UsageError(f"{where}{message} (see `{self.prog} --help`)")


def _one_line(message: str) -> str:
    """`message` with control characters (newlines, escapes) shown escaped, so it stays one harmless line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hexarotor", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="fly one scenario")
    run.add_argument("scenario", help="a scenario file or the name of a shipped scenario (see `hexarotor list`)")
    run.add_argument("--allocation",
                     help=f"override the allocator ({', '.join(ALLOCATORS)}; default: the scenario's)")
    run.add_argument("--controller",
                     help=f"override the controller ({', '.join(CONTROLLERS)}; default: the scenario's)")
    run.add_argument("--duration", type=float, help="override the duration (s; default: the scenario's)")
    _vehicle_option(run)
    run.add_argument("--summary", help="where to write the JSON summary (default: a new folder under runs/)")
    run.add_argument("--log", metavar="FILE.parquet",
                     help="also write every control step to this Parquet file (columns: docs/timeseries.md; "
                          "default: none)")
    _recording_options(run)
    run.set_defaults(handler=cmd_run)

    compare = commands.add_parser("compare", help="fly one scenario with several allocators")
    compare.add_argument("scenario", help="a scenario file or the name of a shipped scenario (see `hexarotor list`)")
    compare.add_argument("--allocations", default="nominal,adaptive,oracle",
                         help="comma-separated allocators (" + ", ".join(ALLOCATORS)
                              + "; default: nominal,adaptive,oracle)")
    compare.add_argument("--controllers", help="comma-separated controllers, each flown with every allocator ("
                         + ", ".join(CONTROLLERS) + "; default: the scenario's)")
    compare.add_argument("--duration", type=float, help="override the duration (s; default: the scenario's)")
    _vehicle_option(compare)
    compare.add_argument("--summary", help="where to write the JSON summaries (default: a new folder under runs/)")
    _recording_options(compare)
    compare.set_defaults(handler=cmd_compare)

    from hexarotor.campaign.survival import START_STEP, VARIATIONS

    surviving = commands.add_parser("survival", help="how often each allocator survives one fault: the scenario "
                                                     "flown many times, its fault starts shifted or its seed changed")
    surviving.add_argument("scenario",
                           help="a scenario file or the name of a shipped scenario (see `hexarotor list`)")
    surviving.add_argument("--allocations", default="nominal,robust",
                           help="comma-separated allocators (" + ", ".join(ALLOCATORS)
                                + "; default: nominal,robust)")
    surviving.add_argument("--flights", type=int, default=24, help="flights per allocator (default 24)")
    surviving.add_argument("--vary", choices=VARIATIONS, default="starts",
                           help="starts: shift every fault by a multiple of --start-step; seeds: another seed per "
                                "flight (only for flights with sensor noise or turbulence, refused otherwise; "
                                "default: starts)")
    surviving.add_argument("--start-step", type=float, default=START_STEP,
                           help=f"shift between two fault starts (s, default {START_STEP})")
    surviving.add_argument("--duration", type=float, help="override the duration (s; default: the scenario's)")
    _vehicle_option(surviving)
    surviving.add_argument("--json", action="store_true", help="print JSON")
    surviving.set_defaults(handler=cmd_survival)

    model = commands.add_parser("model", help="allocation matrix, hover thrust and fault floor of a vehicle, or its "
                                              "MJCF")
    _vehicle_option(model)
    model.add_argument("--tilt-deg", type=float, help="rotor tilt magnitude (deg; default: the airframe's)")
    model.add_argument("--arm-length", type=float, help="distance of every rotor from the centre of mass (m; "
                                                        "default: the airframe's)")
    model.add_argument("--json", action="store_true", help="print JSON")
    model.add_argument("--mjcf", metavar="FILE",
                       help="write the vehicle's MJCF (with its scene) to FILE and stop (default: the report)")
    model.add_argument("--no-scene", action="store_true", help="with --mjcf: the vehicle alone, without floor, "
                                                               "light and camera")
    model.add_argument("--force", action="store_true", help="with --mjcf: replace FILE if it exists")
    model.add_argument("--pairs", action="store_true", help="also the ACAI after the total loss of every pair of "
                                                            "rotors (N(N-1)/2 values)")
    model.add_argument("--axes", metavar="AXES",
                       help="the ACAI on these wrench axes, a comma-separated subset of Fx, Fy, Fz, Mx, My, Mz (e.g. "
                            "Fz,Mx,My,Mz: what a fully actuated vehicle flies with as a flat one; default: the "
                            "actuated axes)")
    model.add_argument("--px4", nargs="?", const="", metavar="FILE",
                       help="also the PX4 stack's mixer geometry for this vehicle and every PX4 parameter it reads, "
                            "from FILE (.params or .ulg) or, without FILE, PX4 v1.12.3's defaults, with where each "
                            "came from (default: off)")
    model.set_defaults(handler=cmd_model)

    listing = commands.add_parser("list", help="list the shipped scenarios, campaigns and airframes")
    listing.set_defaults(handler=cmd_list)

    bench = commands.add_parser("bench", help="closed-loop cost as a ratio to raw mj_step")
    bench.add_argument("--scenario", help="the scenario flown (default: circle_fault; with --vehicle: circle, whose "
                                          "lack of faults fits any rotor count)")
    bench.add_argument("--allocation", choices=ALLOCATORS,
                       help="the allocation flown (default: the scenario's own with --scenario, else adaptive)")
    _vehicle_option(bench)
    bench.add_argument("--duration", type=float, help="simulated seconds per measurement (default: the scenario's)")
    bench.add_argument("--repeats", type=int, default=5,
                       help="measurements of each kind; the best is reported (default: 5)")
    bench.add_argument("--no-record", action="store_true", help="skip the recording-overhead measurement")
    bench.add_argument("--batch-size", type=int, default=256,
                       help="vehicles in the batch measurement (0: none; default: 256)")
    bench.add_argument("--batch-threads", type=int, help="threads of the batch (default: the machine's cores)")
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.set_defaults(handler=cmd_bench)

    from hexarotor.cli.campaign import add_parser
    from hexarotor.cli.inspect import add_parser as add_inspection
    from hexarotor.cli.px4 import add_airframe_parser, add_log_parser
    from hexarotor.cli.px4 import add_parser as add_px4

    add_parser(commands)
    add_inspection(commands)
    add_px4(commands)
    add_log_parser(commands)
    add_airframe_parser(commands)
    _state_flag_defaults(parser)
    return parser


def _state_flag_defaults(parser: argparse.ArgumentParser) -> None:
    """Every on/off flag's help ends with its default (off); every option states its default (a test checks)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _state_flag_defaults(sub)
        elif isinstance(action, argparse._StoreTrueAction) and action.help and "default" not in action.help:
            action.help += " (default: off)"


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code. Ctrl-C, SIGTERM and SIGHUP stop a flight at the next step boundary
    (summary and recording kept) for the whole command, not only inside the loop."""
    with STOP:
        try:
            args = _parser().parse_args(argv)
            return args.handler(args)
        except (ScenarioError, UsageError, RecordingError) as error:
            print(_one_line(f"hexarotor: {error}"), file=sys.stderr)
            return EXIT_BAD_INPUT
        except KeyboardInterrupt:
            print(f"hexarotor: {STOP.reason}", file=sys.stderr)
            return STOP.exit_code
        except BrokenPipeError:  # the reader of our output left (`| head`): what it read is all it wanted
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
