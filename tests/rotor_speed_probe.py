"""A test plug-in that asks for the rotor-speed feedback: the nominal allocation, keeping what it was handed (the
N speeds, their source and age) as its state, which the log records at every control step."""

import numpy as np
from numba import njit

from hexarotor.controllers.allocation.base import no_energy
from hexarotor.controllers.allocation.nominal import ROW, NominalAllocator, nominal_kernel
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.physics.rotors import FEEDBACK_EXTRAS


@njit(cache=True, _nrt=False)
def probe_kernel(wrench, xi, dt, p, state, effectiveness, measured, thrust_out, estimate_out, rotor_speeds):
    """λ = B⁺ W_des, and the feedback into the state."""
    nominal_kernel(wrench, xi, dt, p, state, effectiveness, measured, thrust_out, estimate_out)
    for i in range(rotor_speeds.shape[0]):
        state[i] = rotor_speeds[i]


@njit(cache=True, _nrt=False)
def wrong_kernel(wrench, xi, dt, p, state, effectiveness, measured, thrust_out, estimate_out, one, two):
    """A kernel with two arguments too many."""
    nominal_kernel(wrench, xi, dt, p, state, effectiveness, measured, thrust_out, estimate_out)


class SpeedProbe(NominalAllocator):
    """The nominal allocation that records the rotor-speed feedback."""

    name = "speed_probe"
    function = probe_kernel

    def internal_state(self) -> np.ndarray:
        return np.zeros(self.rotor_count + FEEDBACK_EXTRAS)

    def kernel(self) -> KernelSpec:
        return KernelSpec(type(self).function, ROW.pack({"inverse": self.allocation_inverse}),
                          np.zeros(self.rotor_count + FEEDBACK_EXTRAS), energy=no_energy)


class WrongProbe(SpeedProbe):
    function = wrong_kernel
