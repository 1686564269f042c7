"""The controller interface: measured state and reference → desired wrench, adaptation signal and tracking errors."""

from typing import Protocol

import numpy as np


class Controller(Protocol):
    """A control law for the fully actuated vehicle.

    W_des = [F; M]: body-frame force (N) and moment about the centre of mass (N·m). ξ: the adaptation signal
    −g(x)ᵀ∂V₀/∂x of the controller's own Lyapunov function V₀, which lets every allocator (the adaptive one
    included) work with it unchanged. Layouts of state and reference: controllers.state_layout.
    """

    name: str
    #: (name, width) of the tracking errors `compute` writes, in order: the log's error columns.
    error_fields: tuple[tuple[str, int], ...]

    def compute(
        self,
        state: np.ndarray,
        rotation: np.ndarray,
        reference: np.ndarray,
        wrench_out: np.ndarray,
        adaptation_signal_out: np.ndarray,
        errors_out: np.ndarray,
    ) -> float:
        """state (12), R body→world (3×3), reference (33) → W_des (6), ξ (6), errors; returns V₀."""
