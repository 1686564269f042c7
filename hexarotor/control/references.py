"""Analytic references: each writes (value, first derivative, second derivative), 9 numbers, for time t (s).

Position references are in the world frame (m); attitude references are ZYX Euler angles (rad). `hover`,
`circle` and `lissajous` are all per-axis sinusoids offset + A sin(2π f t + φ); `step` is piecewise constant;
`land` descends at a constant speed.
"""

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from numba import njit

from hexarotor.controllers.kernel import KernelSpec


class Reference(Protocol):
    """A smooth (or piecewise constant) reference signal of three components."""

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write [value (3), rate (3), acceleration (3)] at time t (s)."""


@njit(cache=True)
def sinusoid_reference(
    t: float, amplitude: np.ndarray, angular_frequency: np.ndarray, phase: np.ndarray, offset: np.ndarray,
    out: np.ndarray,
) -> None:
    """out = [c + A sin(ωt + φ), Aω cos(ωt + φ), −Aω² sin(ωt + φ)] per axis."""
    for i in range(3):
        angle = angular_frequency[i] * t + phase[i]
        s, c = math.sin(angle), math.cos(angle)
        out[i] = offset[i] + amplitude[i] * s
        out[3 + i] = amplitude[i] * angular_frequency[i] * c
        out[6 + i] = -amplitude[i] * angular_frequency[i] ** 2 * s


@njit(cache=True)
def step_reference(t: float, times: np.ndarray, values: np.ndarray, out: np.ndarray) -> None:
    """out = [values[k], 0, 0] with k the last index whose times[k] ≤ t (times ascending, times[0] = −inf)."""
    k = 0
    while k + 1 < times.shape[0] and times[k + 1] <= t:
        k += 1
    for i in range(3):
        out[i] = values[k, i]
        out[3 + i] = 0.0
        out[6 + i] = 0.0


@njit(cache=True, _nrt=False)
def sinusoid_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """The reference stage kernel of `Sinusoid`: p = [A, 2πf, φ, offset] (3 each)."""
    sinusoid_reference(t, p[0:3], p[3:6], p[6:9], p[9:12], out)


@njit(cache=True, _nrt=False)
def steps_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """The reference stage kernel of `Steps`: p = [n, times (n, the first −inf), values (3n, row-major)]."""
    n = int(p[0])
    step_reference(t, p[1 : 1 + n], p[1 + n : 1 + 4 * n].reshape((n, 3)), out)


@njit(cache=True, _nrt=False)
def descent_kernel(t: float, p: np.ndarray, out: np.ndarray) -> None:
    """The reference stage kernel of `Descent`: p = [position (3), start (s), speed (m/s), final height (m)]:
    the position until `start`, then z falling at `speed` to the final height, held there."""
    fall = p[4] * max(t - p[3], 0.0)
    z = max(p[2] - fall, p[5])
    out[0], out[1], out[2] = p[0], p[1], z
    for i in range(3, 9):
        out[i] = 0.0
    if t > p[3] and z > p[5]:
        out[5] = -p[4]


def _vector(value: tuple[float, ...] | np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)))


@dataclass(frozen=True)
class Sinusoid:
    """Per axis offset + amplitude · sin(2π frequency t + phase); frequency in Hz, phase in rad."""

    amplitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frequency: tuple[float, float, float] = (0.0, 0.0, 0.0)
    phase: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _arrays: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        arrays = (
            _vector(self.amplitude), 2.0 * math.pi * _vector(self.frequency), _vector(self.phase), _vector(self.offset)
        )
        object.__setattr__(self, "_arrays", arrays)

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write [value, rate, acceleration] at t (s)."""
        amplitude, angular_frequency, phase, offset = self._arrays
        sinusoid_reference(t, amplitude, angular_frequency, phase, offset, out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        return KernelSpec(sinusoid_kernel, np.concatenate(self._arrays))


def hover(position: tuple[float, float, float]) -> Sinusoid:
    """Hold a set point (m or rad)."""
    return Sinusoid(offset=tuple(position))


def circle(
    radius: float, period: float, altitude: float, center: tuple[float, float] = (0.0, 0.0)
) -> Sinusoid:
    """Counter-clockwise horizontal circle seen from above, starting at (cx + r, cy, altitude) at t = 0."""
    frequency = 1.0 / period
    return Sinusoid(
        amplitude=(radius, radius, 0.0),
        frequency=(frequency, frequency, 0.0),
        phase=(math.pi / 2.0, 0.0, 0.0),
        offset=(center[0], center[1], altitude),
    )


@dataclass(frozen=True)
class Steps:
    """Piecewise-constant set point: `initial` until times[0], then values[k] from times[k] on (s, ascending)."""

    initial: tuple[float, float, float]
    times: tuple[float, ...] = ()
    values: tuple[tuple[float, float, float], ...] = ()
    _arrays: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.times) != len(self.values):
            raise ValueError("step reference needs one value per time")
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("step times must increase")
        times = np.array((-np.inf, *self.times), dtype=np.float64)
        values = np.array((self.initial, *self.values), dtype=np.float64).reshape(-1, 3)
        object.__setattr__(self, "_arrays", (times, values))

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write [value, 0, 0] at t (s)."""
        times, values = self._arrays
        step_reference(t, times, values, out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        times, values = self._arrays
        return KernelSpec(steps_kernel, np.concatenate([[times.size], times, values.ravel()]))


@dataclass(frozen=True)
class Descent:
    """A landing: hold `position` (m, world) until `start` (s), then descend at `speed` (m/s) to `height` (m, the
    centre of mass's z where the descent ends; None: where it stands on its gear on the floor, set by
    `for_standing_height`) and hold. Rate −speed while descending; no acceleration (the rate steps at the start and
    the end)."""

    position: tuple[float, float, float]
    start: float
    speed: float
    height: float | None = None

    def for_standing_height(self, standing_height: float) -> "Descent":
        """This descent, ending at `standing_height` (m: the centre of mass's z on the gear) unless it names its
        own height. A descent that ends below it would press the vehicle into the floor for the rest of the
        flight: a position error the controller and an adaptive allocation integrate."""
        return self if self.height is not None else replace(self, height=standing_height)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        height = 0.0 if self.height is None else self.height
        return KernelSpec(descent_kernel, np.array([*self.position, self.start, self.speed, height],
                                                   dtype=np.float64))

    def evaluate(self, t: float, out: np.ndarray) -> None:
        """Write [value, rate, acceleration] at t (s)."""
        spec = self.kernel()
        descent_kernel(t, spec.parameters, out)
