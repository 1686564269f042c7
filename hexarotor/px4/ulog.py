"""PX4 flight logs (ULog) read with pyulog: a topic as named arrays, errors as one line."""

from pathlib import Path

import numpy as np

from hexarotor.errors import UsageError


def read_ulog(path: str | Path):
    """The pyulog.ULog of a file (UsageError for one that is not a readable ULog)."""
    from pyulog import ULog

    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{path}: is a folder; give a PX4 .ulg log")
    if not path.exists():
        raise UsageError(f"{path}: no such file (a PX4 .ulg log)")
    if not path.is_file():
        raise UsageError(f"{path}: not a regular file (a PX4 .ulg log)")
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
