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
        """f(true_state[12], draws[≥ draws], p, measured_out[≥ 12]) and its parameter row; a kernel of five
        arguments also gets the rotor stage's row (hexarotor.sensing.onboard)."""


@njit(cache=True, _nrt=False)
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


#: Most control steps a `RealisticSensors` may delay its measurement by.
MAX_DELAY_STEPS = 200
# The realistic model's parameter row: σ (12), bias (12), delay D, hold H, then its state: the step counter, the
# ring buffer's head and the ring of the last D + 1 true states.
BIAS, DELAY, HOLD, COUNTER, HEAD, RING = 12, 24, 25, 26, 27, 28


@njit(cache=True, _nrt=False)
def realistic_kernel(true_state: np.ndarray, draws: np.ndarray, p: np.ndarray, measured_out: np.ndarray) -> None:
    """measured = (the true state D steps ago) + bias + σ ⊙ z, refreshed every H steps and held in between (the
    engine keeps `measured_out` from step to step). The ring starts filled with the first true state."""
    slots = int(p[DELAY]) + 1
    counter, head = int(p[COUNTER]), int(p[HEAD])
    if counter == 0:
        for k in range(slots):
            for i in range(STATE_SIZE):
                p[RING + STATE_SIZE * k + i] = true_state[i]
    for i in range(STATE_SIZE):
        p[RING + STATE_SIZE * head + i] = true_state[i]
    if counter % int(p[HOLD]) == 0:
        oldest = (head + 1) % slots  # D steps ago
        for i in range(STATE_SIZE):
            measured_out[i] = p[RING + STATE_SIZE * oldest + i] + p[BIAS + i] + draws[i] * p[i]
    p[COUNTER] = counter + 1
    p[HEAD] = (head + 1) % slots


@dataclass(frozen=True)
class RealisticSensors:
    """Gaussian noise (`std`, 12) plus a constant `bias` (12, SI units, radians), a delay of `delay_steps` control
    steps and an update every `hold_steps` control steps (sample and hold: a slower sensor)."""

    std: tuple[float, ...] = (0.0,) * STATE_SIZE
    bias: tuple[float, ...] = (0.0,) * STATE_SIZE
    delay_steps: int = 0
    hold_steps: int = 1
    name = "realistic"

    def __post_init__(self) -> None:
        GaussianSensors(self.std)  # the same check of σ
        bias = np.asarray(self.bias, dtype=np.float64)
        if bias.shape != (STATE_SIZE,) or not np.all(np.isfinite(bias)):
            raise ValueError(f"bias must be {STATE_SIZE} finite values, got {self.bias!r}")
        if not 0 <= self.delay_steps <= MAX_DELAY_STEPS or self.hold_steps < 1:
            raise ValueError("need 0 ≤ delay_steps ≤ 200 and hold_steps ≥ 1")

    @property
    def draws(self) -> int:
        """Standard-normal draws per control step (none when every σ is zero)."""
        return GaussianSensors(self.std).draws

    def kernel(self) -> KernelSpec:
        """The engine's kernel; its row ends with the delay ring (the engine rewrites it at every start)."""
        head = [float(self.delay_steps), float(self.hold_steps), 0.0, 0.0]
        ring = np.zeros(STATE_SIZE * (self.delay_steps + 1))
        return KernelSpec(realistic_kernel, np.concatenate([self.std, self.bias, head, ring]).astype(np.float64))
