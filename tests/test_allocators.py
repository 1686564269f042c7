"""Allocators: exactness of nominal and oracle, the adaptive law's update and read-out."""

import numpy as np
import pytest

from hexarotor.controllers.allocation import AdaptiveAllocator, NominalAllocator, OracleAllocator
from hexarotor.controllers.allocation.adaptive import parameter_error_energy
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import build_model

B = read_vehicle(build_model()).allocation_matrix
RNG = np.random.default_rng(3)


def random_wrench() -> np.ndarray:
    return RNG.normal(size=6) * np.array([3, 3, 20, 0.5, 0.5, 0.3])


def allocate(allocator, wrench, xi=None, dt=0.001):
    thrust, estimate = np.empty(6), np.empty(6)
    allocator.allocate(wrench, np.zeros(6) if xi is None else xi, dt, thrust, estimate)
    return thrust, estimate


def test_nominal_is_exact_without_faults() -> None:
    wrench = random_wrench()
    thrust, estimate = allocate(NominalAllocator(B), wrench)
    np.testing.assert_allclose(B @ thrust, wrench, atol=1e-12)
    assert np.isnan(estimate).all()


@pytest.mark.parametrize("seed", range(10))
def test_oracle_restores_the_desired_wrench_for_random_faults(seed: int) -> None:
    rng = np.random.default_rng(seed)
    effectiveness = rng.uniform(0.05, 1.0, size=6)
    wrench = random_wrench()
    thrust, estimate = allocate(OracleAllocator(B, effectiveness), wrench)
    np.testing.assert_allclose(B @ (effectiveness * thrust), wrench, atol=1e-12)
    np.testing.assert_array_equal(estimate, effectiveness)


def test_adaptive_starts_nominal_and_updates_by_the_law() -> None:
    allocator = AdaptiveAllocator(B, gain=0.7)
    wrench, xi = random_wrench(), RNG.normal(size=6)
    thrust, estimate = allocate(allocator, wrench, xi, dt=0.002)
    np.testing.assert_allclose(thrust, np.linalg.solve(B, wrench), atol=1e-12)
    np.testing.assert_allclose(estimate, 1.0, atol=1e-12)
    np.testing.assert_allclose(allocator.theta, 0.7 * 0.002 * np.outer(B.T @ xi, wrench), atol=1e-15)
    allocator.reset()
    assert not allocator.theta.any()


def test_adaptive_at_the_ideal_parameter_is_exact_and_reads_out_the_effectiveness() -> None:
    effectiveness = np.array([0.7, 0.8, 0.65, 0.75, 0.85, 0.7])
    allocator = AdaptiveAllocator(B, gain=1.0)
    ideal = (np.diag(1 / effectiveness) - np.eye(6)) @ np.linalg.inv(B)  # Θ*
    allocator.theta[:] = ideal
    wrench = random_wrench()
    thrust, estimate = allocate(allocator, wrench)  # xi = 0: no update
    np.testing.assert_allclose(B @ (effectiveness * thrust), wrench, atol=1e-11)
    np.testing.assert_allclose(estimate, effectiveness, atol=1e-12)
    assert allocator.parameter_error_energy(effectiveness) == pytest.approx(0.0, abs=1e-20)


def test_parameter_error_energy_is_the_trace_formula() -> None:
    effectiveness = RNG.uniform(0.3, 1.0, size=6)
    theta = RNG.normal(size=(6, 6))
    gain = 0.4
    error = theta - (np.diag(1 / effectiveness) - np.eye(6)) @ np.linalg.inv(B)
    expected = np.trace(error.T @ np.diag(effectiveness) @ error) / (2 * gain)
    energy = parameter_error_energy(theta.ravel(), np.linalg.inv(B).ravel(), effectiveness, gain)
    assert energy == pytest.approx(expected, rel=1e-12)


def test_adaptive_rejects_a_non_positive_gain() -> None:
    with pytest.raises(ValueError):
        AdaptiveAllocator(B, gain=0.0)
