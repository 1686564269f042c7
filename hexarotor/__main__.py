"""`python -m hexarotor` and the `hexarotor` command.

Importing the command line (numpy, MuJoCo, numba) takes about a second. A Ctrl-C, SIGTERM or SIGHUP in that time
ends the command after the imports, with one line and exit code 128 + the signal number, instead of a traceback
(a second signal ends it at once). An interrupt raised inside an extension module's initialisation reaches Python
as an ImportError caused by the interrupt, so the cause chain is what is checked.
"""

import signal
import sys
from types import FrameType

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_received: list[int] = []


class _StartupStop(KeyboardInterrupt):
    """A second stop signal while the command was still starting."""


def _stop_during_startup(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    if len(_received) > 1:
        raise _StartupStop(signum)


def _caused_by_a_stop(error: BaseException | None) -> bool:
    while error is not None:
        if isinstance(error, KeyboardInterrupt):
            return True
        error = error.__cause__ or error.__context__
    return False


def _stopped() -> int:
    signum = _received[0] if _received else signal.SIGINT
    print(f"hexarotor: stopped by {signal.Signals(signum).name} during start-up", file=sys.stderr)
    return 128 + signum


def main() -> int:
    """Start the command line; returns the exit code."""
    previous = {signum: signal.signal(signum, _stop_during_startup) for signum in _STOP_SIGNALS}
    try:
        try:
            from hexarotor.cli import main as cli_main
        except BaseException as error:
            if _caused_by_a_stop(error):
                return _stopped()
            raise
        if _received:
            return _stopped()
        return cli_main()  # installs its own handlers at once, and puts these back when it returns
    except KeyboardInterrupt:  # only in the instant between the import and cli_main's own handlers
        return _stopped()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


if __name__ == "__main__":
    sys.exit(main())
