"""Model mismatch: what the controller and the allocator believe about the vehicle, against what MuJoCo flies.

The believed vehicle is the true one with its mass and inertia scaled, its rotor tilt and arm length off by an
error, and its centre of mass believed elsewhere: m', J' and B' (built from a second compiled model with the
believed geometry, then with moments taken about the believed centre of mass) go to every plug-in, while the
physics keeps the truth. Thrust limits and motor lag are not part of the mismatch.
"""

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from hexarotor.vehicle import VehicleProperties, read_vehicle
from hexarotor.vehicle.model import VehicleOverrides, build_model


@dataclass(frozen=True)
class ModelError:
    """mass_scale, inertia_scale: believed / true (> 0); tilt_error_deg: believed − true tilt (deg); arm_length_error:
    believed − true arm (m); center_of_mass_offset: where the believed centre of mass is, body frame (m)."""

    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    tilt_error_deg: float = 0.0
    arm_length_error: float = 0.0
    center_of_mass_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def exact(self) -> bool:
        """True when the controller knows the vehicle exactly."""
        return self == ModelError()


def believed_vehicle(model: mujoco.MjModel, overrides: VehicleOverrides, error: ModelError) -> VehicleProperties:
    """The vehicle as the plug-ins see it: the truth read from `model`, perturbed by `error` (the scenario's vehicle
    `overrides` give the rest of the believed model)."""
    truth = read_vehicle(model)
    if error.exact:
        return truth
    tilt = math.degrees(math.acos(float(np.clip(truth.rotor_axes[0, 2], -1.0, 1.0))))
    believed = replace(overrides, tilt_deg=tilt + error.tilt_error_deg,
                       arm_length=truth.arm_length() + error.arm_length_error,
                       mass=truth.mass * error.mass_scale,
                       inertia=tuple(float(x) for x in np.diag(truth.inertia) * error.inertia_scale))
    vehicle = read_vehicle(build_model(believed))
    matrix = vehicle.allocation_matrix.copy()
    offset = np.asarray(error.center_of_mass_offset, dtype=np.float64)
    matrix[3:] -= np.cross(offset, matrix[:3].T).T  # moments about the believed centre of mass
    return replace(vehicle, allocation_matrix=matrix, rotor_positions=vehicle.rotor_positions - offset,
                   thrust_min=truth.thrust_min, thrust_max=truth.thrust_max,
                   motor_time_constant=truth.motor_time_constant, gravity=truth.gravity)
