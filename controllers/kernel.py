"""How a plug-in hands its batched kernel to the engine: a numba function with its stage's fixed signature, and the
flat float64 parameters (and, for an allocator, the initial state) it reads.

Stage signatures (all arrays float64; p = the plug-in's parameter row, s = its state row):

    controller:  f(measured[12], rotation[3, 3], reference[33], p, wrench_out[6], xi_out[6], errors_out
                   [, rotor_speeds[N + 2]]) -> V₀
    allocation:  f(wrench[6], xi[6], dt, p, s, effectiveness[N], measured[12], thrust_out[N], estimate_out[N]
                   [, rotor_speeds[N + 2]]) -> None
                 energy(p, s, effectiveness[N]) -> (1/2δ) tr(Θ̃ᵀΛΘ̃) or 0, for the log's full Lyapunov function
    position reference:  f(t, p, out[9]) -> None       (value, rate, acceleration)
    attitude reference:  f(t, p, out[24]) -> None      (η, η̇, η̈, then R (9), Ω, Ω̇:
                                                        hexarotor.control.attitude_references)

`effectiveness` is the true Λ: only an allocator that `knows_effectiveness` may read it in `f`; `energy` is the
testbed's diagnostic and may always. `measured` is the state the controller sees (position m, world velocity m/s,
ZYX Euler angles rad, body rates rad/s), for allocators that estimate from it (RLS, fault detection). In the engine
it is 16 long: [12:15] the IMU's specific force at the centre of mass (m/s², body frame, bias-corrected) and [15]
1 where the sensor model gives it (the onboard suite with its filter), else 0. N is the
vehicle's rotor count: a kernel reads it from the length of `thrust_out`.

A controller or allocator that asks for rotor-speed feedback takes one argument more, `rotor_speeds` (the engine
reads the kernel's signature): N speeds (rad/s), then their source and age (s), hexarotor.physics.rotors
(FEEDBACK_NONE, FEEDBACK_ESC or FEEDBACK_TRUE; the indices `rotor_speeds[N]` and `[N + 1]`). With the onboard
suite they are its ESC telemetry's last reading, held between readings and aged; none without ESC telemetry. With
a sensor model of the state alone (`gaussian`, `realistic`) they are the rotors' true speeds. A thrust-lag rotor
has none (NaN).

Parameter rows with sections (`RowLayout`): the row starts with a header of k + 1 numbers, the start of each of its
k named sections and the end of the last; `section(p, i)` is section i's view. The rotor count and the wrench
dimension then never share a stride, and a kernel that extends another's row (rls and fdi extend the constrained
allocation's) appends sections instead of computing absolute offsets.
"""

import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

#: The arguments of a controller's and of an allocator's kernel (one more: it asks for the rotor-speed feedback).
CONTROLLER_ARGUMENTS, ALLOCATION_ARGUMENTS = 7, 9


def argument_count(function: Any) -> int:
    """How many arguments a kernel (a numba dispatcher or a plain function) takes."""
    return len(inspect.signature(getattr(function, "py_func", function)).parameters)


@dataclass(frozen=True)
class KernelSpec:
    """A plug-in's kernel (`function`, and `energy` for an allocator), its parameters and its initial state.

    `function` is a numba kernel (`@njit`, no allocation: compiled into the engine's step) or a plain Python
    function with the same signature (NumPy, allocation allowed: the batch it flies in then runs in the
    interpreter, at Python speed). Either must be a module-level function of an importable module."""

    function: Any
    parameters: np.ndarray
    state: np.ndarray = field(default_factory=lambda: np.empty(0))
    energy: Any = None

    @property
    def names(self) -> tuple[tuple[str, str], ...]:
        """(module, name) of the kernel functions, for the engine's generated dispatch."""
        functions = [self.function] + ([self.energy] if self.energy is not None else [])
        python = [getattr(f, "py_func", f) for f in functions]
        return tuple((f.__module__, f.__qualname__) for f in python)

    @property
    def arguments(self) -> int:
        """How many arguments `function` takes: its stage's, or one more for a kernel that asks for the rotor-speed
        feedback (see the module's docstring)."""
        return argument_count(self.function)

    @property
    def compiled(self) -> bool:
        """True when every function is a numba kernel."""
        functions = [self.function] + ([self.energy] if self.energy is not None else [])
        return all(hasattr(f, "py_func") for f in functions)


@njit(cache=True, _nrt=False)
def due(k: int, increment: float) -> bool:
    """Whether a task of rate f runs at control step k, `increment` = f Δt: ⌊k f Δt⌋ moved on (always at step 0).
    A rate that does not divide the control rate keeps its mean (300 Hz at 1 kHz: 300 runs a second)."""
    return k == 0 or math.floor(k * increment + 1e-9) > math.floor((k - 1) * increment + 1e-9)


@njit(cache=True, inline="always")
def section(p: np.ndarray, index: int) -> np.ndarray:
    """Section `index` of a parameter row laid out by `RowLayout` (a view)."""
    return p[int(p[index]):int(p[index + 1])]


@dataclass(frozen=True)
class RowLayout:
    """The named sections of a flat float64 parameter row, in order; `pack` writes the header of section starts
    that kernels read with `section(p, i)` (i = `index(name)`)."""

    names: tuple[str, ...]

    @classmethod
    def of(cls, *names: str) -> "RowLayout":
        return cls(tuple(names))

    def then(self, *names: str) -> "RowLayout":
        """This layout with more sections after its own (an allocator extending another's row)."""
        return RowLayout(self.names + tuple(names))

    def index(self, name: str) -> int:
        """The section number of `name` (its start is p[index], its end p[index + 1])."""
        return self.names.index(name)

    def pack(self, values: dict[str, Sequence[float] | np.ndarray | float]) -> np.ndarray:
        """The row: the header (k + 1 offsets), then every section's values in order (each flattened, row-major)."""
        missing = [name for name in self.names if name not in values]
        unknown = [name for name in values if name not in self.names]
        if missing or unknown:
            raise ValueError(f"row sections: missing {missing}, unknown {unknown}")
        parts = [np.atleast_1d(np.asarray(values[name], dtype=np.float64)).ravel() for name in self.names]
        header = [len(self.names) + 1]
        for part in parts:
            header.append(header[-1] + part.size)
        return np.concatenate([np.asarray(header, dtype=np.float64), *parts])

    def view(self, row: np.ndarray, name: str) -> np.ndarray:
        """Section `name` of a packed row (a view)."""
        i = self.index(name)
        return row[int(row[i]):int(row[i + 1])]

    def spans(self, row: np.ndarray) -> dict[str, tuple[int, int]]:
        """(start, end) of every section of a packed row (a test checks that none overlaps another)."""
        return {name: (int(row[i]), int(row[i + 1])) for i, name in enumerate(self.names)}
