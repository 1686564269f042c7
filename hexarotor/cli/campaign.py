"""`hexarotor campaign FILE`: fly a fault campaign, or print one of its runs as a scenario (`--scenario I`)."""

import argparse
import json
import os
import shlex
import shutil
import sys
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

from hexarotor.campaign.load import load_campaign
from hexarotor.campaign.lock import lock_folder
from hexarotor.campaign.runs import run, scenario, scenario_text
from hexarotor.campaign.shards import (
    BATCH_FLIGHTS,
    MANIFEST,
    ClusterError,
    DaskCluster,
    InProcess,
    LocalProcesses,
    Progress,
    fly_campaign,
    prepare_folder,
    read_manifest,
    read_rows,
    shard_ranges,
)
from hexarotor.engine.stopping import STOP
from hexarotor.errors import UsageError
from hexarotor.io.json_text import json_text

MAX_WORKERS = 1024
#: Most flights of one batch.
MAX_BATCH = 100_000


def add_parser(commands) -> None:
    """The `campaign` subcommand."""
    campaign = commands.add_parser("campaign", help="fly a fault campaign and write its statistics and report")
    campaign.add_argument("file", nargs="?",
                          help="a campaign file, or the name of a shipped one (`hexarotor list`); optional with "
                               "--resume, whose folder remembers it")
    campaign.add_argument("--vehicle", metavar="NAME|PATH",
                          help="fly every run on this airframe instead of the base scenario's (`hexarotor list`; "
                               "default: the base scenario's own)")
    campaign.add_argument("--runs", type=int, help="fault samples (default: the file's `runs`)")
    campaign.add_argument("--out", help="a new folder for the results (default: campaigns/NAME-TIME)")
    campaign.add_argument("--resume", metavar="DIR",
                          help="finish the campaign in DIR (default: none; its file, --runs and --vehicle come from "
                               "the folder, and any given must be the same)")
    where = campaign.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int,
                       help="local worker processes, each flying batches of --batch-size flights (default: the "
                            "machine's cores; 1: this process)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="a Dask scheduler (tcp://HOST:8786) to fly on (default: none, local processes)")
    campaign.add_argument("--threads", type=int,
                          help="MuJoCo threads of each process's batches (default: the machine's cores shared out "
                               "among the --workers: 1 each, or all with --workers 1)")
    campaign.add_argument("--batch-size", type=int, default=BATCH_FLIGHTS, metavar="FLIGHTS",
                          help=f"flights of one batch, whole shards (default: {BATCH_FLIGHTS}, as `hexarotor "
                               "bench`'s, fewer so that every worker has one; a stop loses the batches in flight)")
    campaign.add_argument("--record-worst", type=int, default=0, metavar="K",
                          help="fly the K worst flights of each allocation again into one Rerun recording "
                               "(default: 0, none)")
    campaign.add_argument("--scenario", type=int, metavar="I",
                          help="print run I as a scenario TOML and stop (default: none, fly the campaign)")
    campaign.add_argument("--allocation",
                          help="with --scenario: the allocation to print it with (default: the campaign's first)")
    campaign.set_defaults(handler=cmd_campaign)


def cmd_campaign(args: argparse.Namespace) -> int:
    """Fly (or resume) the campaign, then write statistics.json, report.md, the plots, and print the table."""
    if args.file is None:
        _from_folder(args)
    campaign = load_campaign(args.file, vehicle=args.vehicle)
    if args.runs is not None:
        campaign = campaign.with_runs(args.runs)
    if args.scenario is not None:
        if args.allocation is not None and args.allocation not in campaign.allocations:
            raise UsageError(f"--allocation: {args.allocation!r} is not one of the campaign's "
                             f"({', '.join(campaign.allocations)})")
        print(scenario_text(campaign, args.scenario, args.allocation), end="")
        return 0
    if args.allocation is not None:
        raise UsageError("--allocation: only with --scenario (the campaign flies all its allocations)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if not 1 <= workers <= MAX_WORKERS:
        raise UsageError(f"--workers: must be 1 to {MAX_WORKERS}, got {workers}")
    threads = args.threads if args.threads is not None else max(1, (os.cpu_count() or 1) // workers)
    if not 1 <= threads <= MAX_WORKERS:
        raise UsageError(f"--threads: must be 1 to {MAX_WORKERS}, got {threads}")
    if not 1 <= args.batch_size <= MAX_BATCH:
        raise UsageError(f"--batch-size: must be 1 to {MAX_BATCH} flights, got {args.batch_size}")
    if not 0 <= args.record_worst <= 100:
        raise UsageError(f"--record-worst: must be 0 to 100, got {args.record_worst}")
    if args.out is not None and args.resume is not None:
        raise UsageError("--out and --resume: give one (a resumed campaign stays in its folder)")
    if args.out == "" or args.scheduler == "" or args.resume == "":
        raise UsageError("--out, --resume and --scheduler need a value")
    # Where to fly is settled before the folder is made: a scheduler that cannot be reached leaves nothing.
    if args.scheduler:
        executor = DaskCluster(args.scheduler)
    else:
        executor = (InProcess(threads, args.batch_size) if workers == 1 else
                    LocalProcesses(workers, threads, args.batch_size))
    # One process at a time in a folder: the lock is taken before the manifest is read, held to the end.
    with ExitStack() as held:
        if args.resume is not None and Path(args.resume).is_dir():
            held.enter_context(lock_folder(Path(args.resume), "--resume"))
        folder, manifest = prepare_folder(campaign, Path(args.out) if args.out else None,
                                          Path(args.resume) if args.resume else None)
        if args.resume is None:
            held.enter_context(lock_folder(folder, "--out"))
        if campaign.log_runs:
            campaign = replace(campaign, log_folder=folder.resolve() / "logs")
        flights = campaign.total_runs * len(campaign.allocations)
        done_runs = sum(len(r) for i, r in enumerate(shard_ranges(campaign)) if i in set(manifest["done"]))
        print(f"campaign {campaign.name}: {campaign.total_runs} runs × {len(campaign.allocations)} allocations "
              f"({', '.join(campaign.allocations)}) = {flights} flights"
              + (f", {done_runs} runs already done" if done_runs else "") + f"\nresults: {folder}", flush=True)
        progress = Progress(campaign.total_runs, done_runs)
        executor.flying = progress.flying
        try:
            manifest = fly_campaign(campaign, folder, manifest, executor, progress.add)
        except KeyboardInterrupt:
            progress.close()
            print(f"hexarotor: campaign stopped ({STOP.reason}); the finished shards are kept. Finish it with:\n"
                  f"  {resume_command(folder)}", file=sys.stderr)
            return STOP.exit_code
        except Exception as error:  # a crashed worker or cluster: what is done is kept
            progress.close()
            print(f"hexarotor: campaign stopped: {_one_line(error)}; the finished shards are kept. Finish it with: "
                  f"{resume_command(folder)}", file=sys.stderr)
            return 1
        progress.close()
        try:
            return _finish(campaign, folder, manifest, args.record_worst, flown=done_runs < campaign.total_runs)
        except KeyboardInterrupt:
            print(f"hexarotor: stopped while writing the results ({STOP.reason}); every flight is kept. Write them "
                  f"with:\n  {resume_command(folder)}", file=sys.stderr)
            return STOP.exit_code


def resume_command(folder: Path) -> str:
    """The command that finishes the campaign in `folder`, as it can be copied and run (its file, --runs and
    --vehicle come from the folder's manifest): `hexarotor` when that is the one on PATH, else the installed
    script's full path (a virtual environment that is not activated, as the README's quick start makes)."""
    return f"{program()} campaign --resume {shlex.quote(str(folder))}"


def program() -> str:
    """How to call this installation's `hexarotor` from a shell: its name when PATH finds this one, else its path."""
    script = Path(sys.executable).parent / "hexarotor"
    if not script.exists():
        return "hexarotor"
    found = shutil.which("hexarotor")
    return "hexarotor" if found is not None and Path(found).resolve() == script.resolve() else shlex.quote(str(script))


def _one_line(error: Exception) -> str:
    """A worker's or the cluster's error in one line: our own message as it is, another's type and first line."""
    if isinstance(error, ClusterError):
        return str(error)
    first = next((line.strip() for line in str(error).splitlines() if line.strip()), "")
    return f"{type(error).__name__}: {first}" if first else type(error).__name__


def _from_folder(args: argparse.Namespace) -> None:
    """`campaign --resume DIR` without FILE: the file, --runs and --vehicle the folder's manifest recorded (a
    given --runs or --vehicle is kept: the manifest's digest then refuses one that differs)."""
    if args.resume is None:
        raise UsageError("campaign: give a campaign FILE (a file or a shipped name, `hexarotor list`), or "
                         "--resume DIR to finish the campaign in DIR")
    manifest = read_manifest(Path(args.resume))
    file = manifest.get("file")
    if not isinstance(file, str) or not file:
        raise UsageError(f"--resume {args.resume}: its manifest does not say which campaign file it holds (a "
                         "folder of an older version): give the FILE too")
    args.file = file
    if args.runs is None and isinstance(manifest.get("runs"), int):
        args.runs = manifest["runs"]
    if args.vehicle is None and isinstance(manifest.get("vehicle"), str):
        args.vehicle = manifest["vehicle"]


def _check_stop() -> None:
    """A stop signal that arrived while the results were being written ends the command now."""
    if STOP.requested:
        raise KeyboardInterrupt


def _finish(campaign, folder: Path, manifest: dict, record_worst: int, flown: bool = True) -> int:
    """Statistics, report and plots, then the worst flights' recording. `flown`: this process flew shards, so
    what was written before describes other rows and is written again (an earlier report kept beside it as
    report.previous.md); otherwise (the resume of a finished campaign) a readable statistics.json and report.md
    are kept as they are and only what is missing or unreadable is written."""
    from hexarotor.campaign.report import plots, table, write_report
    from hexarotor.campaign.statistics import statistics

    STOP.finishing = False  # the flights are over: a second signal may stop the writing at once
    rows = read_rows(folder)
    stats = statistics(rows, list(campaign.allocations))
    _check_stop()
    statistics_path = folder / "statistics.json"
    rebuilt = []
    if flown or not _readable(statistics_path, as_json=True):
        _write_new(statistics_path, json_text(stats) + "\n")
        rebuilt.append(statistics_path.name)
    columns = rows.to_pydict()
    report = folder / "report.md"
    if flown or not _readable(report):
        figures = plots({k: columns[k] for k in columns}, list(campaign.allocations), folder / ".figures")
        _check_stop()
        for figure in figures:
            target = folder / figure.name
            if flown or not target.exists():
                os.replace(figure, target)
        shutil.rmtree(folder / ".figures", ignore_errors=True)
        if _readable(report):  # the user's notes, perhaps: kept beside the new one
            previous, n = folder / "report.previous.md", 1
            while previous.exists():
                n += 1
                previous = folder / f"report.previous-{n}.md"
            os.replace(report, previous)
            print(f"(the earlier report is kept as {previous})")
        write_report(folder, campaign, stats, manifest, [folder / f.name for f in figures])
        rebuilt.append(report.name)
    if not flown:
        kept = [p.name for p in (statistics_path, report) if p.name not in rebuilt]
        if kept:
            print(f"(the results were written before: {' and '.join(kept)} kept as they are"
                  + (f"; {' and '.join(rebuilt)} written again, being missing or unreadable)" if rebuilt else ")"))
        elif rebuilt:
            print(f"({' and '.join(rebuilt)} written again: missing or unreadable)")
    print(table(stats))
    errors = sum(1 for s in columns["status"] if s == "error")
    if errors:
        first = next(e for e in columns["error"] if e)
        print(f"{errors} flights raised an error (status `error`), e.g. {first}", file=sys.stderr)
    rate = manifest.get("vehicle_steps_per_s")
    sessions = manifest.get("sessions", 1)
    print(f"{len(columns['status'])} flights in {manifest['wall_time_s']:.1f} s"
          + (f" (of flying, in all {sessions} runs of the command on this folder)"
             if isinstance(sessions, int) and sessions > 1 else "")
          + (f": {rate:,.0f} vehicle-steps/s" if rate else "") + f" on {manifest['executor']}")
    print(f"statistics: {folder / 'statistics.json'}\nreport: {report}\nflights: {folder / 'shards'} "
          f"(Parquet, one row per flight; manifest: {folder / MANIFEST})")
    if record_worst:
        path, n = folder / "worst.rrd", 1
        while path.exists():  # never replaces an earlier recording
            n += 1
            path = folder / f"worst-{n}.rrd"
        path = record_worst_flights(campaign, columns, record_worst, path)
        print(f"worst flights: {path}")
    return 0


def _readable(path: Path, as_json: bool = False) -> bool:
    """True when `path` is a file that reads as UTF-8 text (and, with `as_json`, parses as JSON)."""
    try:
        text = path.read_text(encoding="utf-8")
        if as_json:
            json.loads(text)
        return True
    except (OSError, ValueError):  # missing, unreadable, not UTF-8 (UnicodeDecodeError is a ValueError), not JSON
        return False


def _write_new(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def record_worst_flights(campaign, columns: dict, k: int, path: Path) -> Path:
    """Fly the k worst flights of each allocation again (diverged first, then by post-fault RMS) into one
    recording, a subtree per flight with its scenario text."""
    import rerun as rr

    from hexarotor.engine import BatchFlight
    from hexarotor.io.recording import Recording, run_root
    from hexarotor.scenario.build import build_simulation

    picked = []
    for allocation in campaign.allocations:
        mine = [i for i, a in enumerate(columns["allocation"]) if a == allocation and columns["status"][i] != "error"]
        rms = columns["post_fault_position_rms_m"]
        mine.sort(key=lambda i: (columns["status"][i] != "diverged", -(rms[i] if rms[i] is not None else 0.0)))
        picked += [(allocation, int(columns["run"][i])) for i in mine[:k]]
    labels = [f"{allocation}-run{index:06d}" for allocation, index in picked]
    first = scenario(campaign, run(campaign, picked[0][1]), picked[0][0])
    with Recording(first, labels, path=path) as recording:
        for (allocation, index), label in zip(picked, labels, strict=True):
            _check_stop()
            flown = scenario(campaign, run(campaign, index), allocation)
            recording.stream.log(f"{run_root(label)}/scenario",
                                 rr.TextDocument(scenario_text(campaign, index, allocation), media_type="text/plain"),
                                 static=True)
            simulation = build_simulation(flown)
            BatchFlight([simulation]).run([[recording.run(label, simulation.model, flown.control_rate,
                                                          simulation.layout.sensor_columns)]])
    return path

