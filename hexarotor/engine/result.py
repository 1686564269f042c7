"""What a flight returns: how it ended, its kept events and its metrics."""

from dataclasses import dataclass, field

from hexarotor.engine.events import Event
from hexarotor.engine.metrics import Metrics


@dataclass(frozen=True)
class RunResult:
    """How a run ended (`completed`, `diverged`, `interrupted` by Ctrl-C or `terminated` by SIGTERM/SIGHUP), what
    happened (the first events of each kind, and per kind how many more were left out) and its metrics."""

    status: str
    steps: int
    sim_time_s: float
    wall_time_s: float
    events: tuple[Event, ...]
    metrics: Metrics
    events_omitted: dict[str, int] = field(default_factory=dict)

    @property
    def diverged(self) -> bool:
        """True when the run was stopped for divergence."""
        return self.status == "diverged"
