"""One process at a time on a campaign folder: an advisory lock (`flock` on `FOLDER/.lock`) held from before the
manifest is read until the process ends. The kernel releases it on any exit, a `kill -KILL` included, so a lock
left by a killed process never blocks; the file keeps the last holder's process id for the message."""

import fcntl
import os
from pathlib import Path
from typing import IO

from hexarotor.campaign.shards import CampaignError

LOCK = ".lock"


def lock_folder(folder: Path, option: str) -> IO[str]:
    """Take `folder`'s lock, or CampaignError (one line naming `option` and the holder) when another process has
    it. Keep the returned file open for as long as the campaign works in the folder; closing it releases the lock.
    (A forked worker inherits the open file and so shares the lock; it never unlocks it, which would release it for
    the campaign process too, and it ends within PARENT_POLL_S of the campaign process's end.)"""
    path = folder / LOCK
    try:
        handle = open(path, "a+", encoding="utf-8")  # held open for the campaign's life
    except OSError as error:
        raise CampaignError(f"{option} {folder}: cannot open its lock file: {error.strerror or error}") from None
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip()[:20]
        handle.close()
        raise CampaignError(f"{option} {folder}: another campaign process{f' (pid {holder})' if holder else ''} "
                            "is working in this folder; wait for it to end, or stop it") from None
    except OSError as error:  # a file system without locks
        handle.close()
        raise CampaignError(f"{option} {folder}: cannot lock it: {error.strerror or error}") from None
    handle.seek(0)
    handle.truncate()
    handle.write(f"{os.getpid()}\n")
    handle.flush()
    return handle
