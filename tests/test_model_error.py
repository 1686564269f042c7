"""Model mismatch: the plug-ins get the believed vehicle (scaled mass and inertia, tilt and arm errors, a shifted
centre of mass) while MuJoCo flies the true one; no error leaves the vehicle exactly as read from the model."""

import math

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle import allocation_matrix_formula, read_vehicle
from hexarotor.vehicle.airframe import load_airframe
from hexarotor.vehicle.model import VehicleOverrides, build_model
from hexarotor.vehicle.model_error import ModelError, believed_vehicle

MODEL = build_model(VehicleOverrides())
TRUTH = read_vehicle(MODEL)


def test_no_error_is_the_truth_bit_for_bit() -> None:
    believed = believed_vehicle(MODEL, load_airframe(), ModelError())
    np.testing.assert_array_equal(believed.allocation_matrix, TRUTH.allocation_matrix)
    assert believed.mass == TRUTH.mass


def test_the_believed_vehicle_has_the_stated_errors() -> None:
    error = ModelError(0.9, 1.2, 2.0, 0.01, (0.01, -0.02, 0.03))
    believed = believed_vehicle(MODEL, load_airframe(), error)
    assert believed.mass == pytest.approx(0.9 * TRUTH.mass, rel=1e-12)
    np.testing.assert_allclose(believed.inertia, 1.2 * TRUTH.inertia, rtol=1e-12)
    expected = allocation_matrix_formula(0.26, math.radians(49.0), 0.016)
    offset = np.array([0.01, -0.02, 0.03])
    expected[3:] -= np.cross(offset, expected[:3].T).T  # r × F about the believed centre of mass
    np.testing.assert_allclose(believed.allocation_matrix, expected, atol=1e-12)
    np.testing.assert_array_equal(believed.thrust_max, TRUTH.thrust_max)
    assert believed.motor_time_constant == TRUTH.motor_time_constant


HOVER = """
duration = 8.0
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
{error}
"""


def settled_altitude(error: str) -> float:
    simulation = build_simulation(scenario_from(HOVER.format(error=error)))
    keep = KeepLog()
    simulation.run([keep])
    return float(keep.log.position[-1, 2])


def test_the_controller_flies_its_belief_while_mujoco_flies_the_truth() -> None:
    """A controller that believes the vehicle 10 % lighter asks for too little thrust: at rest the backstepping
    force is m'g + (1 + K₁K₂) e_x (no integral action), so it settles where (1 + K₁K₂) e_x = 0.1 m g: 0.1154 m low."""
    exact, light = settled_altitude(""), settled_altitude("[model_error]\nmass_scale = 0.9")
    assert abs(exact - 1.0) < 1e-6
    gap = 0.1 * TRUTH.mass * TRUTH.gravity / (1.0 + 2.0 * 8.0)  # K₁ = 2, K₂ = 8
    assert 1.0 - light == pytest.approx(gap, rel=1e-3)


@pytest.mark.parametrize("entry, key", [
    ("mass_scale = 0.0", "model_error.mass_scale"),
    ("tilt_error_deg = 60.0", "model_error.tilt_error_deg"),
    ("center_of_mass_offset = [0.1, 0.0]", "model_error.center_of_mass_offset"),
    ("mass = 2.0", "model_error.mass"),
])
def test_bad_model_error_keys_name_the_key(entry: str, key: str) -> None:
    with pytest.raises(ScenarioError, match=key):
        scenario_from(HOVER.format(error=f"[model_error]\n{entry}"))
