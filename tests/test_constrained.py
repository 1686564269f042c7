"""Constrained allocation: the numba bounded least-squares solver equals scipy's `lsq_linear` (BVLS) on 10,000
random problems to 1e-9; the allocation is the exact inverse where that is within the limits and respects the
limits (with the optimality conditions) where it is not; the priority weights give up yaw first; a lost rotor
is held at zero while the others fly; the constrained oracle flies circle_fault like the oracle, within limits."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from hexarotor.controllers.allocation.bounded_least_squares import solve
from hexarotor.controllers.allocation.constrained import ConstrainedAllocator, ConstrainedOracleAllocator
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import build_model

VEHICLE = read_vehicle(build_model())
B = VEHICLE.allocation_matrix
LIMITS = (np.zeros(6), np.full(6, 10.0))
WEIGHTS = np.array([1.0, 1.0, 1.0, 4.0, 4.0, 0.4])
HOVER = np.array([0.0, 0.0, VEHICLE.mass * 9.81, 0.0, 0.0, 0.0])


def random_problem(rng: np.random.Generator):
    """A weighted allocation problem B diag(Λ) λ ≈ W of random fault, wrench scale and bounds (a tenth of them
    unbounded above or below)."""
    effectiveness = rng.uniform(0.05, 1.0, 6) if rng.random() < 0.5 else rng.uniform(0.7, 1.0, 6)
    weights = np.array([1, 1, 1, 4, 4, rng.choice([0.04, 0.4, 4.0])])
    scale = rng.choice([0.02, 0.2, 1.0, 3.0])
    wrench = HOVER * rng.uniform(0.5, 1.5) + scale * rng.normal(size=6) * np.array([5, 5, 10, 1, 1, 0.5])
    lo, hi = np.zeros(6), np.full(6, 10.0)
    if rng.random() < 0.1:
        lo = np.full(6, -np.inf) if rng.random() < 0.5 else lo
        hi = np.full(6, np.inf) if rng.random() < 0.5 else hi
    return weights[:, None] * B * effectiveness[None, :], weights * wrench, lo, hi


def test_the_solver_equals_scipy_bvls_on_ten_thousand_random_problems() -> None:
    rng = np.random.default_rng(2026)
    worst, active = 0.0, 0
    for _ in range(10_000):
        a, b, lo, hi = random_problem(rng)
        x = solve(a, b, lo, hi)
        reference = lsq_linear(a, b, bounds=(lo, hi), method="bvls", tol=1e-14).x
        worst = max(worst, np.abs(x - reference).max())
        active += bool(np.any((x == lo) | (x == hi)))
    assert worst <= 1e-9, worst
    assert 3_000 < active < 9_000  # both kinds were posed (measured: 6,821 with a bound active; worst 2.5e-12)


def allocate(allocator, wrench):
    thrust, estimate = np.empty(6), np.empty(6)
    allocator.allocate(wrench, np.zeros(6), 0.001, thrust, estimate)
    return thrust, estimate


def test_where_the_wrench_is_deliverable_it_is_the_exact_inverse_whatever_the_weights() -> None:
    rng = np.random.default_rng(1)
    for _ in range(100):
        effectiveness = rng.uniform(0.75, 1.0, 6)
        wrench = HOVER + rng.normal(size=6) * np.array([1, 1, 2, 0.1, 0.1, 0.05])
        exact = np.linalg.solve(B * effectiveness, wrench)
        assert (exact > 0).all() and (exact < 10).all()
        oracle = ConstrainedOracleAllocator(B, rng.uniform(0.1, 5, 6), *LIMITS)
        oracle.observe_effectiveness(effectiveness)
        thrust, estimate = allocate(oracle, wrench)
        np.testing.assert_allclose(thrust, exact, rtol=1e-12)
        np.testing.assert_array_equal(estimate, effectiveness)


def test_where_it_is_not_the_limits_hold_and_no_bound_could_be_released() -> None:
    rng = np.random.default_rng(2)
    allocator = ConstrainedAllocator(B, WEIGHTS, *LIMITS)
    posed = 0
    while posed < 200:
        wrench = HOVER * 2.5 + rng.normal(size=6) * np.array([10, 10, 10, 2, 2, 1])
        exact = np.linalg.solve(B, wrench)
        if (exact >= 0).all() and (exact <= 10).all():
            continue
        posed += 1
        thrust, estimate = allocate(allocator, wrench)
        assert np.isnan(estimate).all()
        assert (thrust >= 0).all() and (thrust <= 10).all()
        gradient = (WEIGHTS[:, None] * B).T @ (WEIGHTS * (B @ thrust - wrench))
        at_lower, at_upper = thrust == 0.0, thrust == 10.0
        assert at_lower.any() or at_upper.any()
        free = ~(at_lower | at_upper)
        scale = np.abs(gradient).max() + 1.0
        assert (gradient[at_lower] >= -1e-9 * scale).all() and (gradient[at_upper] <= 1e-9 * scale).all()
        assert np.abs(gradient[free]).max(initial=0.0) <= 1e-9 * scale


def test_an_undeliverable_yaw_is_given_up_before_force_and_roll_pitch() -> None:
    """A yaw moment of 8 N·m at hover is beyond the rotors (measured: 3.3 N·m of it is given up, while force and
    roll/pitch miss by 0.19 in norm; with equal weights they miss by 0.81)."""
    wrench = HOVER + np.array([0, 0, 0, 0.3, -0.2, 8.0])
    thrust, _ = allocate(ConstrainedAllocator(B, WEIGHTS, *LIMITS), wrench)
    missed = B @ thrust - wrench
    assert np.linalg.norm(missed[:5]) < 0.1 * abs(missed[5])
    even, _ = allocate(ConstrainedAllocator(B, np.ones(6), *LIMITS), wrench)
    assert np.linalg.norm((B @ even - wrench)[:5]) > 3 * np.linalg.norm(missed[:5])


@pytest.mark.parametrize("rotor", range(6))
def test_a_lost_rotor_is_held_at_zero_and_the_other_five_solve_the_rest(rotor: int) -> None:
    effectiveness = np.ones(6)
    effectiveness[rotor] = 0.0
    oracle = ConstrainedOracleAllocator(B, WEIGHTS, *LIMITS)
    oracle.observe_effectiveness(effectiveness)
    thrust, _ = allocate(oracle, HOVER)
    assert thrust[rotor] == 0.0
    others = [i for i in range(6) if i != rotor]
    a = WEIGHTS[:, None] * B[:, others]
    reference = lsq_linear(a, WEIGHTS * HOVER, bounds=(0.0, 10.0), method="bvls", tol=1e-14).x
    np.testing.assert_allclose(thrust[others], reference, atol=1e-9)


@pytest.mark.slow
def test_the_constrained_oracle_flies_circle_fault_like_the_oracle_within_the_limits() -> None:
    """Measured: post-fault RMS 1.293 mm for both (the oracle's commands exceed 10 N for 0.4 % of the steps,
    which the actuator then clips; the constrained oracle's never do)."""
    base = load_scenario("circle_fault")
    results = {kind: build_simulation(base.with_allocation(kind)).run() for kind in ("oracle", "constrained_oracle")}
    metrics = {kind: r.metrics.to_json() for kind, r in results.items()}
    assert all(r.status == "completed" for r in results.values())
    assert metrics["constrained_oracle"]["post_fault_position_rms_m"] <= 1.05 * metrics["oracle"][
        "post_fault_position_rms_m"]
    assert metrics["constrained_oracle"]["max_thrust_n"] <= 10.0 < metrics["oracle"]["max_thrust_n"]
