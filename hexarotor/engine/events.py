"""Run events (fault start, saturation, singularity, divergence, …) and a bounded record of them.

Every event goes to the log sinks (the recording keeps them all); the run's result and JSON summary keep the
first MAX_PER_KIND of each kind and a count of the rest, so a long, saturating flight has a small summary.
"""

from collections import Counter
from dataclasses import dataclass, field

#: Events of one kind kept in a run's result and summary; later ones are only counted.
MAX_PER_KIND = 50


@dataclass(frozen=True)
class Event:
    """Something that happened during a run, at sim time `time_s` (s)."""

    time_s: float
    kind: str
    message: str


@dataclass
class EventRecord:
    """The kept events (time order) and, per kind, how many were left out."""

    limit: int = field(default_factory=lambda: MAX_PER_KIND)
    kept: list[Event] = field(default_factory=list)
    omitted: Counter = field(default_factory=Counter)
    _counts: Counter = field(default_factory=Counter)

    def add(self, event: Event) -> None:
        """Keep `event` if fewer than `limit` of its kind are kept, else count it."""
        self._counts[event.kind] += 1
        if self._counts[event.kind] <= self.limit:
            self.kept.append(event)
        else:
            self.omitted[event.kind] += 1
