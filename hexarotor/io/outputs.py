"""Where a command's results go, checked before the flight, and written so that nothing is lost or corrupted.

- Every output path is checked before any simulation: an existing file is replaced only with `--force`, a folder,
  a device or an unwritable place is refused, and two outputs that are the same file are refused. An output that is
  a file the command reads (its scenario, campaign or airframe file) is refused even with `--force`.
- Without an explicit `--summary`, results go to a new folder `runs/<date>-<time>-<name>/`, created only when the
  flight starts, with `<name>` made safe for a file system (no path separators, no leading dots, bounded length).
- The JSON summary is written to a temporary file beside its target and renamed over it, so a failed write (a
  full disk) never leaves a half-written file or destroys the file it was to replace.
"""

import errno
import os
import re
import socket
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from hexarotor.errors import OutputWriteError, UsageError
from hexarotor.io.json_text import json_text

#: The folder (relative to the working directory) that receives one new sub-folder per command.
RUNS_DIR = Path("runs")
#: Longest folder name derived from a scenario name (file systems allow 255 bytes; the time stamp needs some).
MAX_NAME_LENGTH = 80
#: Names tried for a new run folder before giving up (runs/<stamp>-<name>, then -2, -3, …).
MAX_FOLDER_TRIES = 1000


def safe_folder_name(name: str) -> str:
    """`name` as one harmless path component: letters, digits, `.`, `_` and `-` only (others become `_`), no
    leading dot, at most MAX_NAME_LENGTH characters; `scenario` if nothing is left."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", name).lstrip("._")[:MAX_NAME_LENGTH].rstrip("._")
    return cleaned or "scenario"


def _probe_writable(folder: Path, option: str) -> None:
    """Create and delete a temporary file in `folder`: the only reliable test (as root, os.access says yes to
    /sys; a read-only mount or a full quota shows only on writing)."""
    try:
        handle, probe = tempfile.mkstemp(dir=folder, prefix=".hexarotor-probe-")
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        reason = error.strerror or str(error)
        if error.errno == errno.ENOENT and folder.is_dir():  # /proc, /sys: "No such file" of a folder that is there
            reason = "its file system takes no new files (a special one, such as /proc or /sys)"
        raise UsageError(f"{option}: cannot write in {folder}: {reason}") from None


def check_output_file(given: str, option: str, force: bool) -> Path:
    """`given` as a Path if a result may be written there: a new file in a writable folder, or (with `force`) an
    existing regular file. Otherwise UsageError naming `option`."""
    if given.endswith(("/", os.sep)):
        raise UsageError(f"{option}: {given} names a folder; give a file name")
    path = Path(given)
    try:
        return _checked_file(path, option, force)
    except OSError as error:  # a name too long for the file system, a path through a file, …
        raise UsageError(f"{option}: cannot use {given[:80]}: {error.strerror or error}") from None


def _checked_file(path: Path, option: str, force: bool) -> Path:
    if path.is_dir():
        raise UsageError(f"{option}: {path} is a folder; give a file name")
    if path.exists() or path.is_symlink():
        if not path.is_file():
            raise UsageError(f"{option}: {path} is not a regular file (a device, socket or broken link)")
        if not force:
            raise UsageError(f"{option}: {path} already exists (choose another path or pass --force to replace it)")
    parent = path.parent
    if not parent.is_dir():
        raise UsageError(f"{option}: folder {parent} does not exist")
    _probe_writable(parent, option)
    return path


def check_runs_folder() -> None:
    """RUNS_DIR can hold a new run folder: it is a writable folder, or absent in a writable working directory."""
    try:
        here = Path.cwd()
    except FileNotFoundError:
        raise UsageError("output folder: the working folder no longer exists; change to another one or give "
                         "--summary a full path") from None
    if (RUNS_DIR.exists() or RUNS_DIR.is_symlink()) and not RUNS_DIR.is_dir():
        raise UsageError(f"output folder: {here / RUNS_DIR} exists and is not a folder (a file or a broken link: "
                         "rename it, or choose where to write with --summary)")
    _probe_writable(RUNS_DIR if RUNS_DIR.is_dir() else here, "output folder")


#: Seconds to wait for a viewer's port to accept a connection before the flight.
VIEWER_PROBE_TIMEOUT = 2.0


def check_viewer_address(address: str) -> None:
    """A Rerun viewer listens at `address` (rerun+http://HOST:PORT/proxy): its port accepts a TCP connection.

    Checked before the flight because Rerun itself only gives up on an unreachable viewer after several seconds,
    when the run is over."""
    example = "e.g. rerun+http://127.0.0.1:9876/proxy"
    try:
        parts = urlsplit(address.removeprefix("rerun+"))
        host, port = parts.hostname, parts.port
    except ValueError as error:
        raise UsageError(f"--connect: {address!r} is not a viewer address ({error}; {example})") from None
    if parts.scheme not in ("http", "https") or not host:
        raise UsageError(f"--connect: {address!r} is not a viewer address ({example})")
    try:
        port = port or (443 if parts.scheme == "https" else 9876)
        with socket.create_connection((host, port), timeout=VIEWER_PROBE_TIMEOUT):
            pass
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or str(error) or type(error).__name__
        raise UsageError(f"--connect: no Rerun viewer answers at {address} ({reason}); start one with "
                         "`rerun --bind 127.0.0.1` or write a file with --rrd") from None


def _same_file(a: Path, b: Path) -> bool:
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def refuse_inputs(path: Path, option: str, inputs: Sequence[tuple[str, Path]]) -> None:
    """UsageError when output `path` is one of the files the command reads (`inputs`: (what, path) pairs, e.g.
    ("the scenario file", …)): `--force` replaces results, never what the run is made of."""
    for what, source in inputs:
        try:
            same = _same_file(path, source)
        except OSError:
            continue
        if same:
            raise UsageError(f"{option}: {path} is {what} this command reads; write the output elsewhere "
                             "(--force never replaces an input)")


def input_files(scenario) -> list[tuple[str, Path]]:
    """The files a flight of `scenario` (hexarotor.scenario.parse.Scenario) reads: its scenario file and its
    airframe file."""
    found = []
    if scenario.path is not None:
        found.append(("the scenario file", Path(scenario.path)))
    source = getattr(scenario.airframe, "source", "")
    if source and Path(source).is_file():
        found.append(("the airframe file", Path(source)))
    return found


@dataclass(frozen=True)
class Outputs:
    """Where a run writes: the JSON summary, and the recording (a file, a viewer, or nothing)."""

    summary: Path
    recording: Path | None
    spawn: bool
    connect: str | None

    @property
    def records(self) -> bool:
        """True when a Rerun recording is written or streamed."""
        return self.recording is not None or self.spawn or self.connect is not None


@dataclass(frozen=True)
class OutputPlan:
    """Checked output choices; `create()` makes the run folder (if one is needed) and returns the Outputs."""

    summary: Path | None
    recording: Path | None
    to_file: bool
    spawn: bool
    connect: str | None
    folder_name: str

    def create(self) -> Outputs:
        """Create runs/<time>-<name>[-n]/ when the summary or the recording goes there (a folder that did not
        exist: nothing is overwritten). Call it when the flight is about to start."""
        summary, recording = self.summary, self.recording
        if summary is None or (self.to_file and recording is None):
            folder = _new_run_folder(self.folder_name)
            summary = summary or folder / "summary.json"
            if self.to_file and recording is None:
                recording = folder / "recording.rrd"
        return Outputs(summary, recording, self.spawn, self.connect)


def _new_run_folder(name: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = RUNS_DIR / f"{stamp}-{name}"
    candidate = base
    for n in range(2, MAX_FOLDER_TRIES + 2):
        try:
            candidate.mkdir(parents=True)
            return candidate
        except FileExistsError:
            candidate = base.with_name(f"{base.name}-{n}")
        except OSError as error:
            raise UsageError(f"output folder: cannot create {candidate}: {error.strerror or error}") from None
    raise UsageError(f"output folder: cannot create a new folder beside {base} (tried {MAX_FOLDER_TRIES} names)")


def plan_outputs(
    *, summary: str | None, rrd: str | None, no_record: bool, spawn: bool, connect: str | None, force: bool,
    name: str, inputs: Sequence[tuple[str, Path]] = (),
) -> OutputPlan:
    """Check the output options of `run`/`compare` (all before any simulation). `name` names the run folder;
    `inputs` the files the command reads ((what, path) pairs), which no output may be."""
    if sum([no_record, spawn, connect is not None, rrd is not None]) > 1:
        raise UsageError("choose one of --rrd, --no-record, --spawn and --connect")
    for option, value in (("--summary", summary), ("--rrd", rrd)):
        if value is not None and not value.strip():
            raise UsageError(f"{option}: empty path")
    to_file = not (no_record or spawn or connect is not None)
    summary_path = None if summary is None else check_output_file(summary, "--summary", force)
    recording = None if rrd is None else check_output_file(rrd, "--rrd", force)
    if recording is None and to_file and summary_path is not None:
        beside = summary_path.with_suffix(".rrd")
        if _same_file(beside, summary_path):
            raise UsageError(f"--summary: {summary_path} ends in .rrd, where the recording would go beside it; "
                             "give the summary a .json name or choose the recording's path with --rrd")
        recording = check_output_file(str(beside), "--rrd (beside --summary)", force)
    for option, path in (("--summary", summary_path), ("--rrd", recording)):
        if path is not None:
            refuse_inputs(path, option, inputs)
    if summary_path is not None and recording is not None and _same_file(summary_path, recording):
        raise UsageError(f"--summary and --rrd are the same file ({summary_path}); give each its own path")
    if summary_path is None or (to_file and recording is None):
        check_runs_folder()
    if connect is not None:
        check_viewer_address(connect)
    if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError("--spawn: no display (neither DISPLAY nor WAYLAND_DISPLAY is set) to show a viewer on; "
                         "write a file with --rrd and open it where there is one")
    return OutputPlan(summary_path, recording, to_file, spawn, connect, safe_folder_name(name))


def _write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, then rename it over `path` (atomic on one file system)."""
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes 0600; a result is as readable as any new file
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_table_atomically(path: Path, table, compression: str = "snappy") -> None:
    """Write a pyarrow Table as Parquet to `path` atomically (a temporary file renamed over it)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    buffer = pa.BufferOutputStream()
    pq.write_table(table, buffer, compression=compression)
    _write_bytes(path, buffer.getvalue().to_pybytes())


def write_text_atomically(path: Path, text: str) -> None:
    """Write UTF-8 `text` to `path` atomically (a temporary file renamed over it); OSError if that fails."""
    _write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, document: object) -> None:
    """Write `document` as indented JSON to `path`, atomically; OutputWriteError (one line) if that fails."""
    data = (json_text(document) + "\n").encode("utf-8")
    try:
        _write_bytes(path, data)
    except OSError as error:
        raise OutputWriteError(f"could not write the summary to {path}: {error.strerror or error}") from None
