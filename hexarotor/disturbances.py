"""External disturbances: a wrench on the vehicle body from outside (wind, a push, a tether), on top of gravity and
the rotors. Applied through MuJoCo's `xfrc_applied`: world-frame force (N) and torque (N·m) at the body's centre
of mass. The default is none; wind and gusts will be further plug-ins of this stage."""

from typing import Protocol

import numpy as np


class Disturbance(Protocol):
    """Writes the external wrench [force (3), torque (3)] (world frame, N and N·m, at the centre of mass)."""

    #: True when the wrench does not change in time: it is written once, when the flight starts.
    constant: bool

    def wrench(self, t: float, out: np.ndarray) -> None:
        """The wrench at time t (s) into `out` (6)."""


class NoDisturbance:
    """No external wrench."""

    constant = True

    def wrench(self, t: float, out: np.ndarray) -> None:
        """Zero."""
        out[:] = 0.0


class ConstantWrench:
    """A constant world-frame force (N) and torque (N·m) at the centre of mass."""

    constant = True

    def __init__(self, force: tuple[float, float, float], torque: tuple[float, float, float]) -> None:
        self._wrench = np.concatenate([np.asarray(force, dtype=float), np.asarray(torque, dtype=float)])

    def wrench(self, t: float, out: np.ndarray) -> None:
        """The same wrench at every t."""
        out[:] = self._wrench
