"""Command line: `hexarotor run|compare|model|list|bench`. Exit codes: 0 ok, 2 bad input, 3 diverged."""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from controllers.allocation import ALLOCATORS
from hexarotor.model import VehicleOverrides, build_model
from hexarotor.scenario import Scenario, load_scenario, shipped_scenarios
from hexarotor.schema import ScenarioError
from hexarotor.setup import build_simulation
from hexarotor.simulation import RunResult
from hexarotor.summary import run_summary
from hexarotor.vehicle import read_vehicle

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED, EXIT_INTERRUPTED = 0, 2, 3, 130
RUNS_DIR = Path("runs")


class UsageError(Exception):
    """Bad command-line input (exit code 2)."""


def _output_dir(name: str) -> Path:
    """A new folder runs/<time>-<name>[-n] that does not exist yet."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = RUNS_DIR / f"{stamp}-{name}"
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f"{base.name}-{n}")
    candidate.mkdir(parents=True)
    return candidate


def _summary_path(requested: str | None, name: str, force: bool) -> Path:
    if requested is None:
        return _output_dir(name) / "summary.json"
    path = Path(requested)
    if path.exists() and not force:
        raise UsageError(f"--summary: {path} already exists (choose another path or pass --force to replace it)")
    if not path.parent.is_dir():
        raise UsageError(f"--summary: folder {path.parent} does not exist")
    return path


def _progress(label: str):
    if not sys.stderr.isatty():
        return None

    def report(fraction: float) -> None:
        print(f"\r{label}: {fraction:4.0%}", end="", file=sys.stderr, flush=True)

    return report


def _fly(scenario: Scenario) -> RunResult:
    label = f"{scenario.name} / {scenario.allocation}"
    progress = _progress(label)
    result = build_simulation(scenario).run(progress=progress)
    if progress is not None:
        print("\r" + " " * (len(label) + 7) + "\r", end="", file=sys.stderr)
    return result


def _mm(value: float | None) -> str:
    return "—" if value is None else f"{value * 1e3:.3f}"


TABLE_ROWS = (
    ("status", lambda s: s["status"]),
    ("position RMS [mm]", lambda s: _mm(s["metrics"]["position_rms_m"])),
    ("post-fault RMS [mm]", lambda s: _mm(s["metrics"]["post_fault_position_rms_m"])),
    ("post-fault max [mm]", lambda s: _mm(s["metrics"]["post_fault_position_max_m"])),
    ("post-fault RMS x/y/z [mm]", lambda s: "—" if s["metrics"]["post_fault_axis_rms_m"] is None
        else "/".join(f"{v * 1e3:.2f}" for v in s["metrics"]["post_fault_axis_rms_m"])),
    ("last 5 s RMS [mm]", lambda s: _mm(s["metrics"]["final_position_rms_m"])),
    ("attitude RMS [deg]", lambda s: f"{s['metrics']['attitude_rms_deg']:.4f}"),
    ("max thrust command [N]", lambda s: f"{s['metrics']['max_thrust_n']:.2f}"),
    ("saturated steps [%]", lambda s: f"{100 * s['metrics']['saturated_fraction']:.2f}"),
    ("effectiveness estimate", lambda s: " ".join("—" if v is None else f"{v:.2f}"
        for v in s["metrics"]["effectiveness_estimate"])),
    ("wall time [s]", lambda s: f"{s['wall_time_s']:.2f}"),
)


def _table(summaries: list[dict]) -> str:
    header = ["", *(s["allocation"] for s in summaries)]
    rows = [header] + [[label, *(cell(s) for s in summaries)] for label, cell in TABLE_ROWS]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def _events_text(summary: dict) -> str:
    shown = [e for e in summary["events"] if e["kind"] not in ("run_start", "run_end")]
    return "\n".join(f"  t = {e['time_s']:8.3f} s  {e['kind']}: {e['message']}" for e in shown[:20])


def _write_json(path: Path, document: object) -> None:
    path.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _prepare(args)
    summary_path = _summary_path(args.summary, scenario.name, args.force)
    result = _fly(scenario)
    summary = run_summary(scenario, result)
    _write_json(summary_path, summary)
    print(f"{scenario.name}: {scenario.description}".rstrip(": "))
    print(_table([summary]))
    events = _events_text(summary)
    if events:
        print("events:\n" + events)
    print(f"summary: {summary_path}")
    return _exit_code([result])


def cmd_compare(args: argparse.Namespace) -> int:
    names = [n.strip() for n in args.allocations.split(",") if n.strip()]
    unknown = [n for n in names if n not in ALLOCATORS]
    if not names or unknown:
        given = ", ".join(unknown) or "empty list"
        raise UsageError(f"--allocations: unknown {given} (allowed: {', '.join(ALLOCATORS)})")
    scenario = _prepare(args)
    summary_path = _summary_path(args.summary, scenario.name + "-compare", args.force)
    results, summaries = [], []
    for name in names:
        result = _fly(scenario.with_allocation(name))
        results.append(result)
        summaries.append(run_summary(scenario.with_allocation(name), result))
    _write_json(summary_path, {"scenario": scenario.name, "runs": summaries})
    print(f"{scenario.name}: {scenario.description}".rstrip(": "))
    print(_table(summaries))
    print(f"summary: {summary_path}")
    return _exit_code(results)


def _prepare(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario)
    if getattr(args, "allocation", None):
        scenario = scenario.with_allocation(args.allocation)
    if args.duration is not None:
        scenario = scenario.with_duration(args.duration)
    return scenario


def _exit_code(results: list[RunResult]) -> int:
    if any(r.status == "interrupted" for r in results):
        return EXIT_INTERRUPTED
    return EXIT_DIVERGED if any(r.diverged for r in results) else EXIT_OK


def cmd_model(args: argparse.Namespace) -> int:
    if args.tilt_deg is not None and not 0.0 <= args.tilt_deg < 90.0:
        raise UsageError(f"--tilt-deg: must be in [0, 90), got {args.tilt_deg:g}")
    if args.arm_length is not None and not args.arm_length > 0.0:
        raise UsageError(f"--arm-length: must be positive (m), got {args.arm_length:g}")
    vehicle = read_vehicle(build_model(VehicleOverrides(tilt_deg=args.tilt_deg, arm_length=args.arm_length)))
    matrix = vehicle.allocation_matrix
    condition = float(np.linalg.cond(matrix))
    if not condition < 1e12:
        raise UsageError("the allocation matrix is singular for this geometry: the vehicle is not fully actuated")
    report = {
        "B": matrix.tolist(),
        "condition_number": condition,
        "hover_thrust_n": vehicle.hover_thrust().tolist(),
        "effectiveness_floor": vehicle.effectiveness_floor().tolist(),
        "mass_kg": vehicle.mass,
        "max_thrust_n": vehicle.thrust_max.tolist(),
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return EXIT_OK
    with np.printoptions(precision=5, suppress=True, linewidth=120):
        print("allocation matrix B (rows Fx Fy Fz Mx My Mz, body frame; columns rotors 1-6; N and N·m per N):")
        print(matrix)
    print(f"condition number: {condition:.4f}")
    print("hover thrust [N]: " + " ".join(f"{v:.4f}" for v in report["hover_thrust_n"]))
    print("effectiveness floor (single-rotor fault, hover): "
          + " ".join(f"{v:.3f}" for v in report["effectiveness_floor"]))
    return EXIT_OK


def cmd_list(args: argparse.Namespace) -> int:
    scenarios = shipped_scenarios()
    width = max(len(n) for n in scenarios)
    for name, path in scenarios.items():
        try:
            description = load_scenario(str(path)).description
        except ScenarioError as error:
            description = f"(invalid: {error})"
        print(f"{name.ljust(width)}  {description}")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    from hexarotor.benchmark import benchmark

    if not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration: must be positive, got {args.duration:g}")
    result = benchmark(args.scenario, args.allocation, args.duration, args.repeats)
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        print(f"scenario {result.scenario} ({result.allocation}), {result.physics_steps} physics steps, "
              f"median of {result.repeats}")
        print(f"raw_step_us          {result.raw_step_us:.2f}")
        print(f"closed_loop_step_us  {result.closed_loop_step_us:.2f}")
        print(f"throughput_ratio     {result.throughput_ratio:.3f}")
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hexarotor", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="fly one scenario")
    run.add_argument("scenario", help="a scenario file or the name of a shipped scenario (see `hexarotor list`)")
    run.add_argument("--allocation", help=f"override the allocator ({', '.join(ALLOCATORS)})")
    run.add_argument("--duration", type=float, help="override the duration (s)")
    run.add_argument("--summary", help="where to write the JSON summary (default: a new folder under runs/)")
    run.add_argument("--force", action="store_true", help="replace an existing --summary file")
    run.set_defaults(handler=cmd_run)

    compare = commands.add_parser("compare", help="fly one scenario with several allocators")
    compare.add_argument("scenario")
    compare.add_argument("--allocations", default=",".join(ALLOCATORS), help="comma-separated allocators")
    compare.add_argument("--duration", type=float, help="override the duration (s)")
    compare.add_argument("--summary", help="where to write the JSON summaries (default: a new folder under runs/)")
    compare.add_argument("--force", action="store_true", help="replace an existing --summary file")
    compare.set_defaults(handler=cmd_compare)

    model = commands.add_parser("model", help="allocation matrix, hover thrust and fault floor of the vehicle")
    model.add_argument("--tilt-deg", type=float, help="rotor tilt α (deg)")
    model.add_argument("--arm-length", type=float, help="arm length (m)")
    model.add_argument("--json", action="store_true", help="print JSON")
    model.set_defaults(handler=cmd_model)

    listing = commands.add_parser("list", help="list the shipped scenarios")
    listing.set_defaults(handler=cmd_list)

    bench = commands.add_parser("bench", help="closed-loop cost as a ratio to raw mj_step")
    bench.add_argument("--scenario", default="circle_fault")
    bench.add_argument("--allocation", default="adaptive", choices=ALLOCATORS)
    bench.add_argument("--duration", type=float, default=20.0, help="simulated seconds per measurement")
    bench.add_argument("--repeats", type=int, default=3)
    bench.add_argument("--json", action="store_true", help="print JSON")
    bench.set_defaults(handler=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        return args.handler(args)
    except (ScenarioError, UsageError) as error:
        print(f"hexarotor: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hexarotor: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
