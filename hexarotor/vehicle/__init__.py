"""The vehicle: its rotor table (airframe), the MJCF built from it, its effectiveness matrix, and what the
controllers may know of it, read back from the compiled model.

    airframe.py       the TOML rotor table: load, validate, shipped airframes
    builder.py        the MJCF of an airframe, built with mujoco.MjSpec
    effectiveness.py  B (6×N) from the table, as PX4 builds it
    model.py          a scenario's [vehicle] overrides on the table, compiled
    model_error.py    what the controller believes about the vehicle
    properties.py     VehicleProperties read from the compiled model (m, J, B, limits)
"""

from hexarotor.vehicle.properties import (
    GRAVITY,
    MAX_CONDITION_NUMBER,
    VehicleProperties,
    allocation_matrix,
    allocation_matrix_formula,
    read_vehicle,
    rotor_frames,
)

__all__ = ["GRAVITY", "MAX_CONDITION_NUMBER", "VehicleProperties", "allocation_matrix", "allocation_matrix_formula",
           "read_vehicle", "rotor_frames"]
