"""Stop requests from signals: Ctrl-C (SIGINT), SIGTERM and SIGHUP ask the running flight to stop at the next
control-step boundary, so every sink sees whole chunks and the summary and recording are closed properly.

The first signal only sets a flag that the simulation loop polls. A second one raises KeyboardInterrupt at once
while that can help (during start-up, compilation or a flight step that does not return), but not once a flight
loop has ended and its results are being written: then it is ignored, so the summary is never lost.
The exit code of a stopped command is 128 + the signal number (130, 143, 129), as shells report it.
"""

import signal
import threading
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class StopRequest:
    """The first stop signal received while installed (None until then)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        #: True while results are being finished (set by the flight loop when it ends, cleared when one starts).
        self.finishing = False
        self._previous: dict[int, object] = {}
        self._depth = 0
        #: True in a campaign's worker process: its parent handles the signals and stops it.
        self.disabled = False

    @property
    def requested(self) -> bool:
        """True once a stop signal has arrived."""
        return self.signum is not None

    @property
    def status(self) -> str:
        """The run status a stop gives: `interrupted` for Ctrl-C, `terminated` for SIGTERM and SIGHUP."""
        return "interrupted" if self.signum in (None, signal.SIGINT) else "terminated"

    @property
    def reason(self) -> str:
        """Who asked to stop, in words."""
        if self.signum in (None, signal.SIGINT):
            return "stopped by the user (Ctrl-C)"
        return f"stopped by {signal.Signals(self.signum).name}"

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 for Ctrl-C)."""
        return 128 + (self.signum or signal.SIGINT)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
        elif not self.finishing:
            raise KeyboardInterrupt

    def install(self) -> None:
        """Catch the stop signals (nested calls are counted; only the main thread can install handlers)."""
        self._depth += 1
        if self._depth > 1 or self.disabled or threading.current_thread() is not threading.main_thread():
            return
        self.signum = None
        self.finishing = False
        for signum in STOP_SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)

    def uninstall(self) -> None:
        """Restore the previous handlers when the outermost install ends."""
        self._depth = max(0, self._depth - 1)
        if self._depth:
            return
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()

    def __enter__(self) -> "StopRequest":
        self.install()
        return self

    def __exit__(self, *exc: object) -> None:
        self.uninstall()


#: The process-wide stop request: the command line installs it for its whole run, a bare Simulation.run for its own.
STOP = StopRequest()
