"""Fault feasibility (the thrust-margin LP) against hand-checked cases: a healthy vehicle, one rotor just above and
just below the single-rotor floor `hexarotor model` prints, two opposite rotors lost, and the closed form
u = B⁻¹W that the square B of a hexarotor admits."""

import numpy as np
import pytest

from hexarotor.feasibility import thrust_margin
from hexarotor.model import VehicleOverrides, build_model
from hexarotor.vehicle import read_vehicle

VEHICLE = read_vehicle(build_model(VehicleOverrides()))
B = VEHICLE.allocation_matrix
HOVER = B @ VEHICLE.hover_thrust()


def margin(effectiveness, wrench=HOVER):
    return thrust_margin(B, wrench, np.asarray(effectiveness, dtype=float), VEHICLE.thrust_min, VEHICLE.thrust_max)


def test_a_healthy_vehicle_hovers_with_the_margin_of_its_hover_thrust() -> None:
    result = margin(np.ones(6))
    hover = VEHICLE.hover_thrust()
    assert result.feasible
    assert result.margin_n == pytest.approx(min(hover.min(), (VEHICLE.thrust_max - hover).min()), abs=1e-7)


@pytest.mark.parametrize("rotor", range(6))
def test_the_single_rotor_floor_separates_feasible_from_infeasible(rotor: int) -> None:
    floor = VEHICLE.effectiveness_floor()[rotor]  # what `hexarotor model` prints
    above, below = np.ones(6), np.ones(6)
    above[rotor], below[rotor] = floor + 1e-3, floor - 1e-3
    assert margin(above).feasible
    assert not margin(below).feasible
    assert margin(below).margin_n == pytest.approx(-1e-3 * VEHICLE.thrust_max[rotor], rel=1e-5)


def test_two_opposite_rotors_lost_cannot_hover() -> None:
    lost = np.ones(6)
    lost[[0, 3]] = 0.0  # rotors 1 and 4, opposite on the hexagon
    result = margin(lost)
    assert not result.feasible and result.margin_n < -1.0


def test_the_lp_agrees_with_the_closed_form_of_a_square_allocation_matrix() -> None:
    rng = np.random.default_rng(5)
    for _ in range(200):
        effectiveness = rng.uniform(0.0, 1.0, 6)
        wrench = HOVER + rng.normal(0.0, [2, 2, 3, 0.2, 0.2, 0.1])
        thrust = np.linalg.solve(B, wrench)
        upper = effectiveness * VEHICLE.thrust_max
        closed_form = min((thrust - effectiveness * VEHICLE.thrust_min).min(), (upper - thrust).min())
        result = margin(effectiveness, wrench)
        assert result.margin_n == pytest.approx(closed_form, abs=1e-7)
        assert result.feasible == (closed_form >= -1e-9)
