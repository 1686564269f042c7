"""`hexarotor px4 replay FILE.ulg`: the testbed's PX4 loops fed PX4's logged inputs, against PX4's logged outputs
(hexarotor.px4.replay)."""

import argparse
import json
import math
import re
from pathlib import Path

from hexarotor.errors import UsageError
from hexarotor.io.json_text import json_text
from hexarotor.io.outputs import check_output_file, write_table_atomically, write_text_atomically

EXIT_OK, EXIT_TARGET_MISSED = 0, 1


def add_parser(commands) -> None:
    """The `px4` command and its `replay` subcommand."""
    px4 = commands.add_parser("px4", help="PX4's own loops checked against PX4's flight logs (see `px4 replay -h`)")
    actions = px4.add_subparsers(dest="px4_command", required=True, metavar="{replay}",
                                 help="replay: the loops against a flight log")
    replay = actions.add_parser(
        "replay", help="replay PX4's rate, attitude and mixer loops on a ULog's logged inputs and compare each with "
                       "PX4's logged output, sample by sample")
    replay.add_argument("log", help="a PX4 flight log (.ulg) with the loops' topics at full rate")
    replay.add_argument("--loop", action="append", choices=("rate", "attitude", "mixer"),
                        help="a loop to replay (repeat for several; default: all three)")
    replay.add_argument("--json", action="store_true", help="print the comparison as JSON")
    replay.add_argument("--out", metavar="FILE.parquet",
                        help="write every sample, logged and replayed (columns: docs/px4.md; default: none)")
    replay.add_argument("--force", action="store_true", help="replace --out if it exists")
    replay.set_defaults(handler=cmd_replay)


def add_log_parser(commands) -> None:
    """The `log` command and its `import` subcommand."""
    log = commands.add_parser("log", help="flight logs from elsewhere in the testbed's schema (see `log import -h`)")
    actions = log.add_subparsers(dest="log_command", required=True, metavar="{import}",
                                 help="import: a PX4 ULog as a time-series log")
    imported = actions.add_parser("import", help="write a PX4 flight log (.ulg) as a Parquet time-series log in "
                                                 "the testbed's columns (docs/timeseries.md, docs/px4.md)")
    imported.add_argument("log", help="a PX4 flight log (.ulg)")
    imported.add_argument("--out", metavar="FILE.parquet", required=True,
                          help="the Parquet file to write (required: no default)")
    imported.add_argument("--rotors", type=int, help="the airframe's rotor count (default: CA_ROTOR_COUNT, else "
                                                     "the mixer SYS_AUTOSTART names)")
    imported.add_argument("--force", action="store_true", help="replace --out if it exists")
    imported.set_defaults(handler=cmd_log_import)


def cmd_log_import(args: argparse.Namespace) -> int:
    """Import a ULog; print what was written."""
    from hexarotor.px4.log_import import import_ulog
    from hexarotor.px4.parameters import read_parameters
    from hexarotor.px4.replay import mixer_of

    out = _output(args.out, ".parquet", args.force)
    if not args.log.endswith(".ulg"):
        raise UsageError(f"{args.log}: give a PX4 flight log (.ulg)")
    if args.rotors is not None:
        if not 1 <= args.rotors <= 64:
            raise UsageError(f"--rotors: must be 1 to 64, got {args.rotors}")
        rotors = args.rotors
    else:
        parameters = read_parameters(args.log)
        count = int(parameters.values.get("CA_ROTOR_COUNT", 0))
        rotors = count if count > 0 else len(mixer_of(parameters, args.log)[1]) // 4
    rows = import_ulog(args.log, out, rotors)
    print(f"{out}: {rows} rows of {args.log} ({rotors} rotors; PX4's frames turned to the testbed's)")
    return EXIT_OK


def add_airframe_parser(commands) -> None:
    """The `airframe` command and its `from-px4` subcommand."""
    airframe = commands.add_parser("airframe", help="airframe files from elsewhere (see `airframe from-px4 -h`)")
    actions = airframe.add_subparsers(dest="airframe_command", required=True, metavar="{from-px4}",
                                      help="from-px4: a rotor table from a PX4 vehicle's parameters")
    convert = actions.add_parser(
        "from-px4", help="write a rotor table (models/README.md) from a PX4 .params file or ULog: CA_ROTOR* "
                         "(PX4 v1.13+) or the mixer SYS_AUTOSTART names (v1.12)")
    convert.add_argument("parameters", help="a QGroundControl .params file or a PX4 flight log (.ulg)")
    convert.add_argument("--mass", type=float, required=True, help="the vehicle's mass, kg (required: no default)")
    convert.add_argument("--inertia", type=float, nargs=3, required=True, metavar=("IXX", "IYY", "IZZ"),
                         help="principal moments of inertia, kg·m², body axes (required: no default)")
    convert.add_argument("--thrust-max", type=float,
                         help="each rotor's full thrust, N (default: CA_ROTORi_CT; needed for a v1.12 log)")
    convert.add_argument("--arm-length", type=float,
                         help="hub to centre, m (only for a v1.12 log's mixer geometry; default: none)")
    convert.add_argument("--time-constant", type=float, help="the motors' first-order lag, s (default: 0.02)")
    convert.add_argument("--name", help="the airframe's name (default: the output file's, else the input's)")
    convert.add_argument("--out", metavar="FILE.toml", help="where to write it (default: print it)")
    convert.add_argument("--force", action="store_true", help="replace --out if it exists")
    convert.set_defaults(handler=cmd_airframe_from_px4)


def _output(given: str | None, suffix: str, force: bool) -> Path | None:
    """The --out file (None when not given): ending in `suffix`, new or (with --force) a file to replace."""
    if given is None:
        return None
    if not given.endswith(suffix):
        raise UsageError(f"--out: {given}: must end in {suffix}")
    return check_output_file(given, "--out", force)


def cmd_airframe_from_px4(args: argparse.Namespace) -> int:
    """Convert, check by loading it as an airframe, write or print."""
    from hexarotor.px4.airframe import airframe_from_px4
    from hexarotor.px4.parameters import read_parameters
    from hexarotor.scenario.schema import ScenarioError
    from hexarotor.vehicle.airframe import parse_airframe

    out = _output(args.out, ".toml", args.force)
    if args.name is not None and not re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", args.name):
        raise UsageError(f"--name: {args.name[:40]!r}: letters, digits, '_', '-' and '.' only (1 to 64)")
    stem = out.stem if out is not None else Path(args.parameters).stem
    name = args.name or (re.sub(r"[^A-Za-z0-9_.-]", "_", stem)[:64] or "px4_airframe")
    text = airframe_from_px4(read_parameters(args.parameters), args.mass, tuple(args.inertia), name=name,
                             thrust_max=args.thrust_max, arm_length=args.arm_length,
                             time_constant=args.time_constant)
    try:
        parse_airframe(text, str(out or "the converted airframe"), name)
    except ScenarioError as error:  # e.g. a geometry the testbed refuses: said before anything is written
        raise UsageError(f"{args.parameters}: the converted airframe is not valid (check --mass, --inertia, "
                         f"--arm-length, --thrust-max and the CA_ parameters): {error}") from None
    if out is None:
        print(text, end="")
        return EXIT_OK
    write_text_atomically(out, text)
    print(f"{out}: an airframe of {text.count('[[rotor]]')} rotors from {args.parameters} "
          f"(fly it with --vehicle {out})")
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    """Replay, print the comparison, write the samples; exit 1 when a loop misses the target on a full-rate log."""
    from hexarotor.px4.replay import LOOPS, TARGET_EXCLUDED, TARGET_RMS_RELATIVE, replay

    out = _output(args.out, ".parquet", args.force)
    loops = tuple(dict.fromkeys(args.loop)) if args.loop else LOOPS
    results, parameters = replay(args.log, loops)
    report = {"log": str(args.log), "target": {"rms_relative": TARGET_RMS_RELATIVE, "excluded": TARGET_EXCLUDED},
              "loops": {name: result.metrics() for name, result in results.items()},
              "parameters": parameters.provenance()}
    missed = [f"{name} {axis}" for name, metrics in report["loops"].items() for axis, values in
              metrics["axes"].items() if not values["rms_relative"] <= TARGET_RMS_RELATIVE]
    missed += [f"{name} excluded" for name, metrics in report["loops"].items()
               if metrics["excluded_fraction"] > TARGET_EXCLUDED]
    report["meets_target"] = not missed
    if out is not None:
        _write_samples(results, out)
    if args.json:
        print(json_text(report))
    else:
        _print(report)
        if out is not None:
            print(f"samples: {out}")
    return EXIT_OK if not missed else EXIT_TARGET_MISSED


def _print(report: dict) -> None:
    print(f"{report['log']}: each loop's output replayed from its logged inputs")
    for name, metrics in report["loops"].items():
        reasons = "; ".join(f"{why}: {count}" for why, count in metrics["excluded_reasons"].items()) or "none"
        print(f"  {name:8s} {metrics['samples']} samples, {100 * metrics['excluded_fraction']:.1f} % excluded "
              f"({reasons})")
        for axis, values in metrics["axes"].items():
            relative = values["rms_relative"]
            shown = "n/a" if not math.isfinite(relative) else f"{relative:.4f}"
            print(f"    {axis:6s} rms {values['rms']:.3g}  max {values['max']:.3g}  rms/σ {shown}")
    target = report["target"]
    verdict = "met" if report["meets_target"] else "missed"
    print(f"target (rms/σ ≤ {target['rms_relative']} on every axis, ≤ {100 * target['excluded']:.0f} % excluded): "
          f"{verdict}")


def _write_samples(results: dict, path: Path) -> None:
    """One Parquet file: per loop its time, logged_/replayed_ columns per axis and excluded_ (the loops' sample
    times differ: each loop's columns are its own, padded with nulls to the longest)."""
    import numpy as np
    import pyarrow as pa
    rows = max(len(r.time) for r in results.values())
    columns: dict[str, pa.Array] = {}

    def padded(values: np.ndarray, kind) -> pa.Array:
        mask = np.arange(rows) >= len(values)
        full = np.zeros(rows, dtype=values.dtype)
        full[: len(values)] = values
        return pa.array(full, type=kind, mask=mask)

    first = True
    for name, result in results.items():
        columns["time" if first else f"time_{name}"] = padded(result.time, pa.float64())
        for i, axis in enumerate(result.axes):
            columns[f"logged_{name}_{axis}"] = padded(result.logged[:, i], pa.float64())
            columns[f"replayed_{name}_{axis}"] = padded(result.replayed[:, i], pa.float64())
        columns[f"excluded_{name}"] = padded(result.excluded, pa.bool_())
        first = False
    metadata = {"hexarotor": json.dumps({name: r.metrics() for name, r in results.items()})}
    write_table_atomically(path, pa.table(columns).replace_schema_metadata(metadata))
