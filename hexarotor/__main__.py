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


def _ignore(signum: int, frame: FrameType | None) -> None:
    """A stop signal after the command has finished: nothing is left to stop."""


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
    """Start the command line; returns the exit code. The process entry point: it leaves the stop signals
    ignored when it returns, since all that follows is the interpreter's exit."""
    for signum in _STOP_SIGNALS:
        signal.signal(signum, _stop_during_startup)
    try:
        try:
            from hexarotor.cli.main import main as cli_main
        except BaseException as error:
            if _caused_by_a_stop(error):
                return _stopped()
            raise
        if _received:
            return _stopped()
        for signum in _STOP_SIGNALS:
            # After cli_main returns (its own handlers removed), the process only exits: a late signal must not
            # kill it with a code other than the one cli_main returned for the first.
            signal.signal(signum, _ignore)
        return cli_main()
    except KeyboardInterrupt:  # only in the instant between the import and cli_main's own handlers
        return _stopped()


if __name__ == "__main__":
    sys.exit(main())
