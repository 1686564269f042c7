"""Thrust limits between the allocator and the motors (hexarotor.physics.rotors)."""

import numpy as np
from numba import njit

#: A thrust command beyond this (N) means the loop has diverged (MuJoCo itself rejects values above 1e10).
ABSURD_THRUST = 1e9


@njit(cache=True, _nrt=False)
def apply_thrust(
    thrust_command: np.ndarray, thrust_min: np.ndarray, thrust_max: np.ndarray, clipped_out: np.ndarray,
    saturated_out: np.ndarray,
) -> int:
    """clipped_out[i] = rotor i's command clipped to [min, max] (N; what the motor is asked for); flags clipped
    rotors. Returns a bit mask of the saturated rotors (bit i for rotor i + 1), or −1 if a command is not finite
    or absurdly large (nothing is written then)."""
    for i in range(thrust_command.shape[0]):
        if not abs(thrust_command[i]) < ABSURD_THRUST:
            return -1
    mask = 0
    for i in range(thrust_command.shape[0]):
        value = thrust_command[i]
        if value > thrust_max[i]:
            value = thrust_max[i]
        elif value < thrust_min[i]:
            value = thrust_min[i]
        clipped = value != thrust_command[i]
        saturated_out[i] = 1.0 if clipped else 0.0
        if clipped:
            mask |= 1 << i
        clipped_out[i] = value
    return mask
