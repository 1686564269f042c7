"""Model mismatch: what the controller and the allocator believe about the vehicle, against what MuJoCo flies.

The believed vehicle is the true rotor table with its mass and inertia scaled, its rotor tilts and arm lengths off
by an error, and its centre of mass believed elsewhere: m', J' and B' (built from a second compiled model of the
believed table, then with moments taken about the believed centre of mass) go to every plug-in, while the physics
keeps the truth. Thrust limits and motor lag are not part of the mismatch.
"""

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from hexarotor.vehicle import VehicleProperties, read_vehicle
from hexarotor.vehicle.airframe import Airframe, at_distance, hub_distance, with_tilted_axis
from hexarotor.vehicle.model import (
    MAX_ARM_LENGTH,
    MIN_ARM_LENGTH,
    MIN_INERTIA,
    MIN_MASS,
    VehicleError,
    VehicleOverrides,
    build_model,
)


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


def believed_airframe(airframe: Airframe, error: ModelError) -> Airframe:
    """The rotor table the controller believes in: `airframe` (as flown) with its mass and inertia scaled, every
    rotor's tilt about its arm off by tilt_error_deg (away from zero: |t| + error, its sign kept) and every hub
    arm_length_error further from the centre of mass along its own direction."""
    rotors = []
    for i, rotor in enumerate(airframe.rotors, start=1):
        if error.tilt_error_deg:
            if rotor.tilt_deg is None:
                raise VehicleError("tilt_deg", f"rotor {i} of airframe {airframe.name!r} gives its axis, not a tilt "
                                               "about its arm, so it has no tilt to be wrong about")
            tilt = abs(rotor.tilt_deg) + error.tilt_error_deg
            if abs(rotor.tilt_deg) < 90.0 and not 0.0 <= tilt < 90.0:
                raise VehicleError("tilt_deg", f"must be a number in [0, 90) deg (rotor {i}'s tilt), got {tilt!r}")
            rotor = replace(rotor, tilt_deg=math.copysign(tilt, rotor.tilt_deg))
        if error.arm_length_error:
            believed = hub_distance(rotor) + error.arm_length_error
            if not MIN_ARM_LENGTH <= believed <= MAX_ARM_LENGTH:
                raise VehicleError("arm_length", f"rotor {i}'s distance from the centre of mass must be a number in "
                                                 f"[{MIN_ARM_LENGTH:g}, {MAX_ARM_LENGTH:g}] m, got {believed!r}")
            rotor = at_distance(rotor, believed)
        rotors.append(with_tilted_axis(rotor))
    inertia = tuple(tuple(float(x) * error.inertia_scale for x in row) for row in airframe.inertia)
    mass = airframe.mass * error.mass_scale
    if not mass >= MIN_MASS:
        raise VehicleError("mass", f"must be a number ≥ {MIN_MASS:g} kg, got {mass!r}")
    moments = np.linalg.eigvalsh(np.array(inertia))
    if not moments[0] >= MIN_INERTIA:
        raise VehicleError("inertia", f"principal moments must be ≥ {MIN_INERTIA:g} kg·m², got {moments.tolist()}")
    return replace(airframe, mass=mass, inertia=inertia, rotors=tuple(rotors))


def believed_vehicle(model: mujoco.MjModel, airframe: Airframe, error: ModelError) -> VehicleProperties:
    """The vehicle as the plug-ins see it: the truth read from `model` (compiled from `airframe`, the table with
    the scenario's overrides applied), or, with a model error, read from the believed table's own model, its
    moments taken about the believed centre of mass."""
    truth = read_vehicle(model)
    if error.exact:
        return truth
    vehicle = read_vehicle(build_model(VehicleOverrides(), believed_airframe(airframe, error)))
    matrix = vehicle.allocation_matrix.copy()
    offset = np.asarray(error.center_of_mass_offset, dtype=np.float64)
    matrix[3:] -= np.cross(offset, matrix[:3].T).T  # moments about the believed centre of mass
    return replace(vehicle, allocation_matrix=matrix, rotor_positions=vehicle.rotor_positions - offset,
                   thrust_min=truth.thrust_min, thrust_max=truth.thrust_max,
                   motor_time_constant=truth.motor_time_constant, motor_time_constants=truth.motor_time_constants,
                   gravity=truth.gravity, rotor_physics=truth.rotor_physics)
