"""Rotor faults as loss of effectiveness: rotor i delivers Λᵢ(t) · commanded thrust, 0 ≤ Λᵢ ≤ 1.

Each fault acts on some rotors from `start` (s): abrupt (ramp = 0) or ramped linearly over `ramp` seconds to its
effectiveness, held until `end` (s; the rotor then recovers at once) or forever. Overlapping faults multiply.
Injected into MuJoCo through the actuator gain (`actuator_gainprm[i, 0]`, per vehicle in a batch), which scales
thrust and drag torque; the engine's kernel evaluates the table (`fault_kernel`) at every control step.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from hexarotor.controllers.kernel import KernelSpec

ROTORS = 6


@dataclass(frozen=True)
class Fault:
    """Loss of effectiveness on `rotors` (1-based). `effectiveness` holds one value per listed rotor."""

    rotors: tuple[int, ...]
    effectiveness: tuple[float, ...]
    start: float
    ramp: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        if not self.rotors or any(r < 1 or r > ROTORS for r in self.rotors):
            raise ValueError(f"rotors must be numbers 1 to {ROTORS}, got {self.rotors}")
        if len(self.effectiveness) != len(self.rotors):
            raise ValueError("effectiveness needs one value per rotor")
        if any(not 0.0 <= e <= 1.0 for e in self.effectiveness):
            raise ValueError(f"effectiveness must be in [0, 1], got {self.effectiveness}")
        if self.start < 0.0 or self.ramp < 0.0 or not self.end > self.start + self.ramp:
            raise ValueError("need start ≥ 0, ramp ≥ 0 and end > start + ramp")


@njit(cache=True)
def effectiveness_at(
    t: float, targets: np.ndarray, starts: np.ndarray, ramps: np.ndarray, ends: np.ndarray, out: np.ndarray
) -> None:
    """Λ(t) (6) from the fault table: targets (n×6, 1 where a fault leaves a rotor alone), starts/ramps/ends (n)."""
    for i in range(ROTORS):
        out[i] = 1.0
    for k in range(starts.shape[0]):
        if t < starts[k] or t >= ends[k]:
            continue
        progress = 1.0 if ramps[k] <= 0.0 else min((t - starts[k]) / ramps[k], 1.0)
        for i in range(ROTORS):
            out[i] *= 1.0 - (1.0 - targets[k, i]) * progress


@njit(cache=True)
def fault_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """Λ(t) (6) from a flat fault table p = [n, targets (6n, row-major), starts (n), ramps (n), ends (n)]."""
    n = int(p[0])
    effectiveness_at(t, p[1 : 1 + 6 * n].reshape((n, ROTORS)), p[1 + 6 * n : 1 + 7 * n],
                     p[1 + 7 * n : 1 + 8 * n], p[1 + 8 * n : 1 + 9 * n], out)


@dataclass(frozen=True)
class FaultSchedule:
    """An ordered list of faults, compiled to flat arrays for the per-step kernel."""

    faults: tuple[Fault, ...] = ()
    _table: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.faults)
        targets = np.ones((n, ROTORS))
        for k, fault in enumerate(self.faults):
            for rotor, value in zip(fault.rotors, fault.effectiveness, strict=True):
                targets[k, rotor - 1] = value
        starts = np.array([f.start for f in self.faults], dtype=np.float64)
        ramps = np.array([f.ramp for f in self.faults], dtype=np.float64)
        ends = np.array([f.end for f in self.faults], dtype=np.float64)
        object.__setattr__(self, "_table", (targets, starts, ramps, ends))

    @classmethod
    def of(cls, faults: Sequence[Fault]) -> "FaultSchedule":
        """Schedule from a sequence of faults."""
        return cls(tuple(faults))

    @property
    def first_start(self) -> float | None:
        """Start time (s) of the earliest fault, None without faults."""
        return min((f.start for f in self.faults), default=None)

    def kernel_parameters(self) -> np.ndarray:
        """The flat table `fault_kernel` reads."""
        targets, starts, ramps, ends = self._table
        return np.concatenate([[len(self.faults)], targets.ravel(), starts, ramps, ends])

    def kernel(self) -> KernelSpec:
        """The engine's fault-stage kernel, f(t, p, effectiveness_out[6]), and its table."""
        return KernelSpec(fault_kernel, self.kernel_parameters())

    def effectiveness(self, t: float) -> np.ndarray:
        """Λ(t), 6 values."""
        out = np.empty(ROTORS)
        effectiveness_at(t, *self._table, out)
        return out

    def events(self) -> list[tuple[float, str, str]]:
        """(time_s, kind, message) for every fault start, ramp end and recovery, in time order."""
        events = []
        for fault in self.faults:
            rotors = ", ".join(str(r) for r in fault.rotors)
            values = ", ".join(f"{e:g}" for e in fault.effectiveness)
            verb = "ramps to" if fault.ramp > 0 else "drops to"
            events.append((fault.start, "fault_start", f"rotors {rotors}: effectiveness {verb} {values}"))
            for rotor, effectiveness in zip(fault.rotors, fault.effectiveness, strict=True):
                if effectiveness == 0.0:
                    events.append((fault.start + fault.ramp, "rotor_lost",
                                   f"rotor {rotor}: total loss; five rotors cannot produce every wrench "
                                   "(`hexarotor model` shows where hover stays feasible)"))
            if fault.ramp > 0:
                events.append((fault.start + fault.ramp, "fault_ramp_end", f"rotors {rotors}: ramp complete"))
            if math.isfinite(fault.end):
                events.append((fault.end, "fault_recovery", f"rotors {rotors}: effectiveness back to 1"))
        return sorted(events, key=lambda e: e[0])
