"""The diagonal adaptive allocation (6 parameters): its Lyapunov function V = V₀ + (1/2δ) Σ Λᵢ (d̂ᵢ − d*ᵢ)², computed
here from the log, never increases after a constant fault (and does with a flipped law); under an exciting
attitude reference Λ̂ = 1/(1 + d̂) converges to the true Λ within 2 %; without a fault d̂ stays at zero."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import fly, scenario_from
from test_lyapunov import GAIN, SCENARIO, TOLERANCE

from hexarotor.controllers.allocation.diagonal import DiagonalAdaptiveAllocator

DIAGONAL = SCENARIO.replace('type = "adaptive"', 'type = "diagonal"')
FAULT = (0.7, 0.8, 0.65, 0.75, 0.85, 0.7)


class FlippedDiagonal(DiagonalAdaptiveAllocator):
    """The diagonal law with the sign of d̂̇ flipped (its kernel runs with −δ)."""

    def kernel(self):
        spec = super().kernel()
        parameters = spec.parameters.copy()
        parameters[72] = -self.gain
        return replace(spec, parameters=parameters)


def lyapunov(simulation, log) -> np.ndarray:
    mass, inertia = simulation.vehicle.mass, simulation.vehicle.inertia
    e2 = log.angular_velocity_error
    v0 = 0.5 * ((log.position_error**2).sum(1) + mass * (log.velocity_error**2).sum(1)
                + (log.attitude_error**2).sum(1) + np.einsum("ti,ij,tj->t", e2, inertia, e2))
    effectiveness = log.effectiveness
    error = log.allocator_state - (1.0 / effectiveness - 1.0)
    return v0 + (effectiveness * error**2).sum(1) / (2 * GAIN)


@pytest.mark.slow
def test_the_diagonal_lyapunov_function_never_increases_after_the_fault() -> None:
    simulation, log = fly(scenario_from(DIAGONAL))
    v = lyapunov(simulation, log)
    np.testing.assert_allclose(log.lyapunov, v, rtol=1e-9)  # the engine's V (its energy kernel) agrees
    assert np.diff(v).max() <= TOLERANCE * v[0]
    assert v[-1] < 0.7 * v[0]
    flipped_simulation, flipped = fly(scenario_from(DIAGONAL), allocator_class=FlippedDiagonal, gain=GAIN,
                                      must_complete=False)
    assert np.diff(lyapunov(flipped_simulation, flipped)).max() > 2 * TOLERANCE * v[0]


def exciting(gain: float, ideal: bool, amplitude: str, frequency: str) -> str:
    vehicle = "[vehicle]\nmotor_time_constant = 0.0\nthrust_limits = false\n" if ideal else ""
    return f"""
duration = 30.0
{vehicle}
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[attitude]
type = "lissajous"
amplitude_deg = {amplitude}
frequency = {frequency}
[allocation]
type = "diagonal"
gain = {gain}
[[faults]]
rotors = "all"
effectiveness = {list(FAULT)}
start = 1.0
"""


@pytest.mark.parametrize(("gain", "ideal", "amplitude", "frequency"), [
    (0.1, True, "[20.0, 20.0, 60.0]", "[0.5, 0.35, 0.25]"),  # measured: within 0.007 %
    (0.5, False, "[10.0, 10.0, 30.0]", "[0.3, 0.2, 0.15]"),  # 20 ms motor lag, 0-10 N: within 1.4 %
])
def test_the_estimate_converges_to_the_true_effectiveness_under_excitation(gain, ideal, amplitude,
                                                                           frequency) -> None:
    _, log = fly(scenario_from(exciting(gain, ideal, amplitude, frequency)))
    estimate = log.effectiveness_estimate[-1]
    np.testing.assert_allclose(estimate, FAULT, rtol=0.02)
    # Before the fault it identifies the healthy vehicle (it adapts whenever ξ ≠ 0, but towards Λ = 1).
    assert np.abs(log.effectiveness_estimate[log.time < 1.0] - 1.0).max() < 0.02


def test_without_a_fault_the_correction_stays_at_zero() -> None:
    text = exciting(0.5, False, "[0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0]").split("[[faults]]")[0]
    _, log = fly(scenario_from(text))
    assert np.abs(log.allocator_state).max() < 1e-12
    np.testing.assert_allclose(log.effectiveness_estimate, 1.0, atol=1e-12)
