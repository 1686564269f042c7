"""Sensor models: what the controller measures of the true state (12 values: position m, world velocity m/s, ZYX
Euler angles rad, body rates rad/s). A model's kernel maps the true state and one row of standard-normal draws to
the measured state; the engine draws the rows from the vehicle's own generator (seeded with its `seed`), chunk by
chunk, only for models that declare `draws`.
"""

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit

from hexarotor.controllers.kernel import KernelSpec

#: Values of the state a sensor model measures.
STATE_SIZE = 12


class SensorModel(Protocol):
    """Makes the measured state from the true one in the engine's kernel."""

    #: Standard-normal draws the kernel reads per control step (0: none are drawn).
    draws: int

    def kernel(self) -> KernelSpec:
        """f(true_state[12], draws[≥ draws], p, measured_out[12]) and its parameter row."""


@njit(cache=True)
def gaussian_kernel(true_state: np.ndarray, draws: np.ndarray, p: np.ndarray, measured_out: np.ndarray) -> None:
    """measured = true + σ ⊙ z, with z the row of standard-normal draws and p = σ (12)."""
    for i in range(STATE_SIZE):
        measured_out[i] = true_state[i] + draws[i] * p[i]


@dataclass(frozen=True)
class GaussianSensors:
    """Additive white Gaussian noise with standard deviations `std` (12, SI units, radians); all zero: exact."""

    std: tuple[float, ...] = (0.0,) * STATE_SIZE
    name = "gaussian"

    def __post_init__(self) -> None:
        values = np.asarray(self.std, dtype=np.float64)
        if values.shape != (STATE_SIZE,) or not np.all(np.isfinite(values)) or np.any(values < 0.0):
            raise ValueError(f"std must be {STATE_SIZE} finite values ≥ 0, got {self.std!r}")

    @property
    def draws(self) -> int:
        """Standard-normal draws per control step (none when every σ is zero)."""
        return STATE_SIZE if any(s > 0.0 for s in self.std) else 0

    def kernel(self) -> KernelSpec:
        """The engine's kernel and its parameters (σ)."""
        return KernelSpec(gaussian_kernel, np.asarray(self.std, dtype=np.float64))
