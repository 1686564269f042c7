"""Fault feasibility (the thrust-margin LP) against hand-checked cases: a healthy vehicle, one rotor just above and
just below the single-rotor floor `hexarotor model` prints, two opposite rotors lost, and the closed form
u = B⁻¹W that the square B of a hexarotor admits."""

import numpy as np
import pytest

from hexarotor.faults.feasibility import rotor_loss_hover, thrust_margin
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import VehicleOverrides, build_model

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


def body_weight(roll_deg: float, pitch_deg: float) -> np.ndarray:
    """[m g Rᵀe₃; 0]: the hover wrench in the body frame at a roll and pitch (ZYX, yaw irrelevant)."""
    phi, theta = np.radians(roll_deg), np.radians(pitch_deg)
    up = np.array([-np.sin(theta), np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta)])
    return np.concatenate([VEHICLE.mass * VEHICLE.gravity * up, np.zeros(3)])


def test_after_a_total_loss_hover_exists_only_with_the_opposite_rotor_off() -> None:
    """`hexarotor model`'s table, checked by the LP: at the reported attitude the loss is feasible with zero
    margin and the four working rotors keep 3.66 N; on a 10° grid of roll and pitch (±60°) no attitude gives the
    LP a positive margin, and the level, yaw-free solution leaves ±4.95 N·m of yaw."""
    report = rotor_loss_hover(B, VEHICLE.mass * VEHICLE.gravity, VEHICLE.thrust_min, VEHICLE.thrust_max)
    for r in report:
        assert r.feasible and r.idle_rotors == ((r.rotor + 2) % 6 + 1,)  # the opposite rotor
        effectiveness = np.ones(6)
        effectiveness[r.rotor - 1] = 0.0
        wrench = body_weight(r.roll_deg, r.pitch_deg)
        assert abs(margin(effectiveness, wrench).margin_n) < 1e-6
        kept = [i for i in range(6) if i != r.rotor - 1]
        thrust = np.linalg.lstsq(B[:, kept], wrench, rcond=None)[0]
        np.testing.assert_allclose(B[:, kept] @ thrust, wrench, atol=1e-9)
        working = [t for i, t in zip(kept, thrust, strict=True) if i + 1 not in r.idle_rotors]
        assert r.working_margin_n == pytest.approx(min(min(working), 10.0 - max(working)), abs=1e-6)
        assert r.working_margin_n == pytest.approx(3.66, abs=0.01)
        assert abs(r.level_yaw_moment_nm) == pytest.approx(4.946, abs=1e-3)
        angles = range(-60, 61, 10)
        grid = [margin(effectiveness, body_weight(a, b)).margin_n for a in angles for b in angles]
        assert max(grid) < 1e-6


def test_unlimited_rotors_have_an_infinite_margin_until_one_is_lost() -> None:
    ideal = read_vehicle(build_model(VehicleOverrides(thrust_limits=False)))
    assert np.all(np.isneginf(ideal.thrust_min)) and np.all(np.isposinf(ideal.thrust_max))

    def unlimited(effectiveness) -> tuple[bool, float]:
        result = thrust_margin(B, HOVER, np.asarray(effectiveness, dtype=float), ideal.thrust_min, ideal.thrust_max)
        return result.feasible, result.margin_n

    assert unlimited(np.ones(6)) == (True, np.inf) and unlimited([0.01, 1, 1, 1, 1, 1]) == (True, np.inf)
    # Λ = 0 fixes that rotor's thrust at 0 even without limits; B u = W then misses by rotor 1's share of B⁻¹W.
    assert unlimited([0.0, 1, 1, 1, 1, 1]) == (False, pytest.approx(-VEHICLE.hover_thrust()[0], abs=1e-7))
    # Two lost rotors with limits still give what they gave before: a finite (negative) margin or none.
    assert margin([0.0, 1, 1, 0.0, 1, 1]).feasible is False
