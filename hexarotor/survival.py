"""Per-fault survival: one scenario flown N times per allocation, each time with its faults' starts shifted by a
few milliseconds (`starts`) or with another noise and turbulence seed (`seeds`), so that whether an allocation
survives *this* fault is a rate with an interval instead of one draw.

Why it is needed: on an infeasible fault the vehicle can wander a metre or more without reaching the divergence
limit, and whether it does is decided by the exact state at the moment the fault bites. One flight, or one
campaign row, then says little; 24 shifted starts say how often (README, "In wind"). A flight without sensor
noise or turbulence is the same for every seed: vary its starts.
"""

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hexarotor.campaign_statistics import wilson
from hexarotor.faults import FaultSchedule
from hexarotor.scenario import Scenario

VARIATIONS = ("starts", "seeds")
MAX_FLIGHTS = 1000
#: The default shift between two fault starts (s): a few control periods, off the 1 kHz grid so that each start
#: meets the control loop at another phase.
START_STEP = 0.0037


@dataclass(frozen=True)
class Survival:
    """How one allocation fared over the variants: `diverged` lists the variant indices that diverged."""

    allocation: str
    flights: int
    diverged: tuple[int, ...]

    def to_json(self) -> dict[str, Any]:
        """The counts, the diverged variants and the survival rate with its 95 % Wilson interval."""
        return {"allocation": self.allocation, "flights": self.flights, "diverged": list(self.diverged),
                "survived": wilson(float(self.flights - len(self.diverged)), self.flights)}


def variant(scenario: Scenario, index: int, vary: str, step: float = START_STEP) -> Scenario:
    """Variant `index` of `scenario`: 0 is the scenario itself; `starts` shifts every fault (start and end) by
    index · step seconds, `seeds` replaces the seed by one derived from (seed, index)."""
    if index == 0:
        return scenario
    if vary == "starts":
        shift = index * step
        faults = tuple(replace(f, start=f.start + shift, end=f.end + shift) for f in scenario.faults.faults)
        return replace(scenario, faults=FaultSchedule.of(faults))
    if vary == "seeds":
        seed = int(np.random.SeedSequence([scenario.seed, index]).generate_state(1, np.uint64)[0])
        return replace(scenario, seed=seed)
    raise ValueError(f"vary must be one of {', '.join(VARIATIONS)}, got {vary!r}")


def check_variation(scenario: Scenario, flights: int, vary: str, step: float) -> str | None:
    """Why these variants cannot be flown (a one-line message), or None."""
    if not 1 <= flights <= MAX_FLIGHTS:
        return f"--flights: must be 1 to {MAX_FLIGHTS}, got {flights}"
    if vary == "starts":
        if not scenario.faults.faults:
            return f"{scenario.name}: has no faults whose starts could be shifted (use --vary seeds)"
        if not (np.isfinite(step) and step > 0.0):
            return f"--start-step: must be a positive number of seconds, got {step!r}"
        last = max(f.start for f in scenario.faults.faults) + (flights - 1) * step
        if last >= scenario.duration:
            return (f"--start-step: the last variant's fault would start at {last:g} s, not before the flight's end "
                    f"({scenario.duration:g} s); use fewer flights or a smaller step")
    return None


def tally(allocations: list[str], statuses: list[str], flights: int) -> list[Survival]:
    """Per allocation, from the statuses of allocation-major flights (allocation a, variant k at a·flights + k)."""
    return [Survival(name, flights, tuple(k for k in range(flights) if statuses[a * flights + k] == "diverged"))
            for a, name in enumerate(allocations)]


def table(results: list[Survival]) -> str:
    """The survival table (Markdown)."""
    lines = ["| allocation | flights | diverged | survived [95 % interval] | diverged variants |",
             "|---|---:|---:|---|---|"]
    for r in results:
        rate = r.to_json()["survived"]
        listed = ", ".join(str(k) for k in r.diverged[:12]) + (", …" if len(r.diverged) > 12 else "")
        lines.append(f"| {r.allocation} | {r.flights} | {len(r.diverged)} | {100 * rate['value']:.1f} % "
                     f"[{100 * rate['low']:.1f}, {100 * rate['high']:.1f}] | {listed or '—'} |")
    return "\n".join(lines)
