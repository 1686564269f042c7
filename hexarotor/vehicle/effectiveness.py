"""The effectiveness (allocation) matrix B of an airframe, from its rotor table, as PX4 builds it.

Column i of B (6×N) is the body wrench per newton of rotor i's thrust, about the centre of mass in the body frame,
rows Fx Fy Fz Mx My Mz: [aᵢ ; pᵢ × aᵢ − sᵢ kᵢ aᵢ] with aᵢ the unit thrust axis, pᵢ the hub position, kᵢ the torque
ratio and sᵢ = +1 for a counter-clockwise rotor (its drag torque turns the body clockwise), −1 for a clockwise one
(PX4's `ActuatorEffectivenessRotors::computeEffectivenessMatrix` with thrust coefficient 1 and moment ratio −sᵢkᵢ).
The testbed's controllers read B from the compiled model instead (hexarotor.vehicle.properties), which the tests
hold equal to this one and to the wrench MuJoCo applies.
"""

import numpy as np

from hexarotor.vehicle.airframe import Airframe

#: Row names of B and of every body wrench.
WRENCH_ROWS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")


def effectiveness_matrix(airframe: Airframe) -> np.ndarray:
    """B (6×N): body force (N) and moment about the centre of mass (N·m) per newton of each rotor's thrust."""
    matrix = np.zeros((6, airframe.rotor_count))
    for column, rotor in enumerate(airframe.rotors):
        axis = np.asarray(rotor.axis, dtype=float)
        matrix[:3, column] = axis
        matrix[3:, column] = np.cross(np.asarray(rotor.position, dtype=float), axis) \
            - rotor.spin_sign * rotor.torque_ratio * axis
    return matrix


def rank(matrix: np.ndarray) -> int:
    """Numerical rank of B (singular values above 1e-9 of the largest)."""
    singular = np.linalg.svd(matrix, compute_uv=False)
    return int(np.sum(singular > 1e-9 * singular[0])) if singular.size and singular[0] > 0 else 0
