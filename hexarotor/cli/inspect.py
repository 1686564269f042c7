"""`hexarotor inspect FILE.rrd` (what a recording holds) and `hexarotor plot FILE.rrd|FILE.parquet` (PNG figures
of its flights side by side), both without a display."""

import argparse
from dataclasses import replace
from pathlib import Path

from hexarotor.errors import UsageError
from hexarotor.io.json_text import json_text

#: Events listed per run by `inspect` (all of them with --json).
SHOWN_EVENTS = 20


def add_parser(commands) -> None:
    """The `inspect` and `plot` subcommands."""
    inspect = commands.add_parser("inspect", help="what a recording holds: runs, entities, duration, steps, events, "
                                                  "the stored scenario and summaries (no viewer needed)")
    inspect.add_argument("file", help="a Rerun recording (.rrd) written by `run`, `compare` or `campaign`")
    inspect.add_argument("--scenario", action="store_true", help="also print the stored scenario file")
    inspect.add_argument("--entities", action="store_true", help="also list every entity path")
    inspect.add_argument("--json", action="store_true", help="print all of it as JSON")
    inspect.set_defaults(handler=cmd_inspect)

    plot = commands.add_parser("plot", help="PNG figures of the flights of a recording or a time-series log, side "
                                            "by side: position, error, attitude, thrust, effectiveness")
    plot.add_argument("file", nargs="+", help="a Rerun recording (.rrd) or a time-series log (.parquet: `run --log`, "
                                              "`log import`); several: their flights together")
    plot.add_argument("--overlay", action="store_true", help="draw every flight on the same axes instead of one "
                                                             "column each")
    plot.add_argument("--out", metavar="DIR",
                      help="folder for the figures (default: FILE's name without its suffix + '-figures', beside it)")
    plot.add_argument("--force", action="store_true", help="replace figures that exist in the folder")
    plot.set_defaults(handler=cmd_plot)


def _recording(path: str):
    from hexarotor.io.recording_reader import RecordingReader

    if not path.endswith(".rrd"):
        raise UsageError(f"{path}: a recording ends in .rrd (for a .parquet time-series log use `hexarotor plot`)")
    return RecordingReader(Path(path))


def cmd_inspect(args: argparse.Namespace) -> int:
    reader = _recording(args.file)
    runs = []
    for run in reader.runs:
        time, _ = reader.series(f"/runs/{run}/plots/position")
        events = reader.events(run)
        summary = reader.summary(run)
        runs.append({"run": run, "plot_rows": reader.rows(f"/runs/{run}/plots/position"),
                     # the flight's simulated time (its summary's); for a run cut off before its summary, the
                     # last plot row's (a plot row is logged at the start of its control step)
                     "duration_s": (float(summary["simulated_s"]) if summary and "simulated_s" in summary
                                    else float(time[-1]) if time.size else 0.0),
                     "steps": summary.get("steps") if summary else None,
                     "status": summary.get("status") if summary else "no summary (the run did not finish)",
                     "events": [{"time_s": t, "event": e} for t, e in events],
                     "metrics": summary.get("metrics") if summary else None})
    scenario = reader.static_text("/scenario")
    document = {"file": str(reader.path), "bytes": reader.path.stat().st_size,
                "truncated_bytes": reader.truncated_bytes, "runs": runs, "entities": reader.entities,
                "scenario": scenario}
    if args.json:
        print(json_text(document))
        return 0
    print(f"{reader.path}: {document['bytes'] / 1e6:.1f} MB, {len(runs)} run(s), {len(reader.entities)} entities")
    if reader.truncated_bytes:
        print(f"the recording is cut off (its run was stopped while writing it): its last {reader.truncated_bytes} "
              "bytes hold no whole message and are left out; the rest is read")
    for run in runs:
        metrics = run["metrics"] or {}
        rms = metrics.get("position_rms_m")
        print(f"\nrun {run['run']}: {run['status']}, {run['steps'] if run['steps'] is not None else '?'} control "
              f"steps, {'' if run['steps'] is not None else 'at least '}{run['duration_s']:.3f} s simulated, "
              f"{run['plot_rows']} plot rows"
              + (f", position RMS {rms * 1e3:.3f} mm" if rms is not None else ""))
        shown = run["events"][:SHOWN_EVENTS]
        for event in shown:
            print(f"  t = {event['time_s']:8.3f} s  {event['event']}")
        if len(run["events"]) > len(shown):
            print(f"  … and {len(run['events']) - len(shown)} more (--json lists them all)")
    if args.entities:
        print("\nentities:\n" + "\n".join(f"  {e}" for e in reader.entities))
    if args.scenario:
        print("\nscenario:\n" + (scenario or "(none stored)"))
    elif scenario:
        print(f"\nthe stored scenario: {len(scenario.splitlines())} lines (--scenario prints it)")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from hexarotor.io.flight_figures import FIGURES, write_figures
    from hexarotor.io.recording_reader import RecordingReader, flights_of_recording, flights_of_timeseries

    flights, origins = [], []
    for given in args.file:
        if given.endswith(".rrd"):
            found = flights_of_recording(RecordingReader(Path(given)))
        elif given.endswith(".parquet"):
            found = flights_of_timeseries(Path(given))
        else:
            raise UsageError(f"{given}: give a recording (.rrd) or a time-series log (.parquet)")
        if not found or all(flight.time.size == 0 for flight in found):
            raise UsageError(f"{given}: holds no flight with time series, so there is nothing to plot (a flight "
                             "that ended before its first control step, or a recording interrupted before its "
                             "first chunk?)")
        flights += found
        origins += [Path(given).stem] * len(found)
    names = [flight.name for flight in flights]
    for i, flight in enumerate(flights):  # the same run name in two files: say which file
        if names.count(flight.name) > 1:
            flights[i] = replace(flight, name=f"{flight.name} ({origins[i]})")
    source = Path(args.file[0])
    if args.out is not None and not args.out.strip():
        raise UsageError("--out: an empty name; give a folder (or leave --out out for the default beside FILE)")
    folder = Path(args.out) if args.out else source.with_name(source.name.rsplit(".", 1)[0] + "-figures")
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--out: {folder} is a file; give a folder")
    folders = [name for name in FIGURES if (folder / name).is_dir()]
    if folders:
        raise UsageError(f"--out: {folder / folders[0]} is a folder where a figure goes; it is not replaced, even "
                         "with --force (move it, or choose another folder)")
    existing = [name for name in FIGURES if (folder / name).exists()]
    if existing and not args.force:
        raise UsageError(f"--out: {folder / existing[0]} exists (choose another folder or pass --force to replace "
                         "the figures)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--out: cannot create {folder}: {error.strerror or error}") from None
    shown = ", ".join(Path(f).name for f in args.file)
    paths = write_figures(flights, folder, f"{shown}: {', '.join(f.name for f in flights)}", overlay=args.overlay)
    print(f"{len(paths)} figures of {len(flights)} flight(s) in {folder}:")
    for path in paths:
        print(f"  {path}")
    return 0
