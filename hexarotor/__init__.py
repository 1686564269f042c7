"""hexarotor: a MuJoCo testbed for fault-tolerant multirotor flight control (any airframe as a rotor table)."""

import functools
import hashlib
import os
import shutil
import sys
import time
from importlib.util import find_spec
from pathlib import Path

__version__ = "0.1.0"

#: numba cache folders (one per version of the source) kept besides the current one; older ones are removed once
#: they have not changed for a day (another process may still be using a recent one).
KEPT_NUMBA_CACHES = 3
STALE_AFTER_S = 86400.0


@functools.cache
def _source_digest() -> str:
    """A digest of this package's source, hexarotor.controllers included: read once a process (the source it runs
    is the one it imported)."""
    roots = [Path(__file__).resolve().parent]
    spec = find_spec("hexarotor.controllers")
    if spec is not None and spec.submodule_search_locations:
        roots += [Path(p).resolve() for p in spec.submodule_search_locations]
    digest = hashlib.sha256()
    for path in sorted({f for root in roots for f in root.rglob("*.py")}):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def _source_cache_folder() -> Path:
    """$XDG_CACHE_HOME/hexarotor/numba/<digest of this package's source>."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "hexarotor" / "numba"
    return base / _source_digest()


def _numba_cache_dir() -> None:
    """Point numba's cache at a folder named for a digest of this package's source (hexarotor and
    hexarotor.controllers), unless the user chose one or numba is already imported.

    numba's own cache checks a kernel's file only: a kernel whose callee changed in another file (the allocators
    all call controllers/allocation/linear.py) would load its old machine code, callee included. A folder per
    version of the source makes every change recompile (once)."""
    if "NUMBA_CACHE_DIR" in os.environ or "numba" in sys.modules:
        return
    try:
        folder = _source_cache_folder()
        base = folder.parent
        folder.mkdir(parents=True, exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = str(folder)
        older = sorted((p for p in base.iterdir() if p.is_dir() and p != folder), key=lambda p: p.stat().st_mtime,
                       reverse=True)
        now = time.time()
        for stale in older[KEPT_NUMBA_CACHES:]:
            if now - stale.stat().st_mtime > STALE_AFTER_S:
                shutil.rmtree(stale, ignore_errors=True)
    except OSError:
        pass  # an unwritable home: numba's default cache (next to the sources) as before


def numba_cache_follows_source() -> bool:
    """True when numba caches into the folder of this version of the source (see _numba_cache_dir): then a kernel
    compiled before any change to the package is never loaded after it. False when the user set NUMBA_CACHE_DIR,
    numba was imported before hexarotor with another folder, or the home folder cannot be written."""
    from numba.core import config

    try:
        return bool(config.CACHE_DIR) and Path(config.CACHE_DIR).resolve() == _source_cache_folder().resolve()
    except OSError:
        return False


_numba_cache_dir()
