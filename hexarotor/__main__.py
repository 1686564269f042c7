"""`python -m hexarotor` and the `hexarotor` command.

The command line module imports numpy, MuJoCo and numba, which takes a second: a Ctrl-C, SIGTERM or SIGHUP in that
time ends the command with one line and exit code 128 + the signal number instead of a traceback.
"""

import signal
import sys
from types import FrameType


class _StartupStop(KeyboardInterrupt):
    """A stop signal that arrived while the command was still starting."""


def _stop_during_startup(signum: int, frame: FrameType | None) -> None:
    raise _StartupStop(signum)


def main() -> int:
    """Start the command line; returns the exit code."""
    signums = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {signum: signal.signal(signum, _stop_during_startup) for signum in signums}
    try:
        from hexarotor.cli import main as cli_main

        return cli_main()  # installs its own handlers at once, and puts these back when it returns
    except KeyboardInterrupt as stop:
        signum = stop.args[0] if isinstance(stop, _StartupStop) else signal.SIGINT
        print(f"hexarotor: stopped by {signal.Signals(signum).name} during start-up", file=sys.stderr)
        return 128 + signum
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":
    sys.exit(main())
