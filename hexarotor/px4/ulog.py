"""PX4 flight logs (ULog) read with pyulog: a topic as named arrays, errors as one line."""

from pathlib import Path

import numpy as np

from hexarotor.errors import UsageError


def existing_file(path: str | Path, what: str) -> Path:
    """`path` as a Path if it is a regular file; else UsageError saying whether it is a folder, absent or special
    (`what`: the file that was asked for, e.g. "a PX4 .ulg log")."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give {what}")
    if not path.exists():
        raise UsageError(f"{path}: no such file ({what})")
    if not path.is_file():
        raise UsageError(f"{path}: not a regular file ({what})")
    return path


def read_ulog(path: str | Path):
    """The pyulog.ULog of a file (UsageError for one that is not a readable ULog)."""
    from pyulog import ULog

    path = existing_file(path, "a PX4 .ulg log")
    try:
        return ULog(str(path))
    except Exception as error:  # pyulog raises bare exceptions of several kinds on a damaged file
        raise UsageError(f"{path}: not a readable ULog ({type(error).__name__}: {error})") from None


def topic(log, name: str, fields: list[str], path: str = "", instance: int = 0) -> dict[str, np.ndarray]:
    """{field: float64 array} of a logged topic, with `timestamp` (µs); UsageError naming the topic or field the
    log lacks."""
    found = [d for d in log.data_list if d.name == name and d.multi_id == instance]
    if not found:
        raise UsageError(f"{path}: the log has no topic {name!r} (instance {instance})")
    data = found[0].data
    missing = [f for f in ["timestamp", *fields] if f not in data]
    if missing:
        raise UsageError(f"{path}: topic {name!r} has no field {', '.join(missing)}")
    return {f: np.asarray(data[f], dtype=np.float64) for f in ["timestamp", *fields]}


def has_topic(log, name: str, instance: int = 0) -> bool:
    """Whether the log holds the topic."""
    return any(d.name == name and d.multi_id == instance for d in log.data_list)


def latest(times: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Index of the last sample of `times` at or before each of `at` (−1: none yet)."""
    return np.searchsorted(times, at, side="right") - 1


def held(log, name: str, field: str, at: np.ndarray, path: str = "", before: float = np.nan,
         absent_ok: bool = False) -> np.ndarray:
    """A topic's field at times `at` (µs): its last sample at or before each, `before` where it has none yet.
    `absent_ok`: NaN throughout when the log lacks the topic (else UsageError naming it)."""
    if absent_ok and not has_topic(log, name):
        return np.full(len(at), np.nan)
    data = topic(log, name, [field], path)
    index = latest(data["timestamp"], at)
    return np.where(index >= 0, data[field][np.maximum(index, 0)], before)
