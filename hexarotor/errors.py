"""Errors the command line turns into one line and an exit code (no traceback)."""


class UsageError(ValueError):
    """Bad command-line input or an unusable output path (exit code 2); str(error) is the one-line message."""


class RecordingError(RuntimeError):
    """The recording could not be started or delivered (str(error) is a one-line message)."""


class OutputWriteError(RuntimeError):
    """A result could not be written (a full disk, say) after the flight; the result was still printed."""
