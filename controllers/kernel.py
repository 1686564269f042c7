"""How a plug-in hands its batched kernel to the engine: a numba function with its stage's fixed signature, and the
flat float64 parameters (and, for an allocator, the initial state) it reads.

Stage signatures (all arrays float64; p = the plug-in's parameter row, s = its state row):

    controller:  f(measured[12], rotation[3, 3], reference[33], p, wrench_out[6], xi_out[6], errors_out) -> V₀
    allocation:  f(wrench[6], xi[6], dt, p, s, effectiveness[6], measured[12], thrust_out[6], estimate_out[6]) -> None
                 energy(p, s, effectiveness[6]) -> (1/2δ) tr(Θ̃ᵀΛΘ̃) or 0, for the log's full Lyapunov function
    position reference:  f(t, p, out[9]) -> None       (value, rate, acceleration)
    attitude reference:  f(t, p, out[24]) -> None      (η, η̇, η̈, then R (9), Ω, Ω̇: hexarotor.attitude_references)

`effectiveness` is the true Λ: only an allocator that `knows_effectiveness` may read it in `f`; `energy` is the
testbed's diagnostic and may always. `measured` is the state the controller sees (position m, world velocity m/s,
ZYX Euler angles rad, body rates rad/s), for allocators that estimate from it (RLS, fault detection).
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class KernelSpec:
    """A plug-in's kernel (`function`, and `energy` for an allocator), its parameters and its initial state."""

    function: Any
    parameters: np.ndarray
    state: np.ndarray = field(default_factory=lambda: np.empty(0))
    energy: Any = None

    @property
    def names(self) -> tuple[tuple[str, str], ...]:
        """(module, name) of the kernel functions, for the engine's generated dispatch."""
        functions = [self.function] + ([self.energy] if self.energy is not None else [])
        return tuple((f.py_func.__module__, f.py_func.__name__) for f in functions)
