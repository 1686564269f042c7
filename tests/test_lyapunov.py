"""The adaptive law's Lyapunov function V = V₀ + (1/2δ) tr(Θ̃ᵀΛΘ̃), computed here from the logged errors, Θ̂ and
the true Λ, must not increase after a constant fault; the thesis's T e_η term or a flipped update law must fail."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import fly, scenario_from

from hexarotor.controllers.allocation import AdaptiveAllocator
from hexarotor.controllers.allocation.base import pseudo_inverse

GAIN = 1.0
# Ideal actuators (the proof's assumptions), a large initial attitude error and weak attitude gains: the
# conditions under which the reference simulation (docs/equations.md) shows the T e_η erratum raising V
# (K₄ ≥ 0.05 keeps integration error small).
SCENARIO = f"""
duration = 4.0
[vehicle]
motor_time_constant = 0.0
thrust_limits = false
[initial]
position = [0.0, 0.0, 1.0]
attitude_deg = [28.6478897565, 68.7549354157, 0.0]   # (0.5, 1.2, 0) rad
[reference]
type = "circle"
radius = 1.0
period = 10.0
altitude = 1.0
[controller]
k3 = 0.5
k4 = 0.05
[allocation]
type = "adaptive"
gain = {GAIN}
[[faults]]
rotors = "all"
effectiveness = [0.7, 0.8, 0.65, 0.75, 0.85, 0.7]
start = 0.0
"""
TOLERANCE = 1e-5  # largest allowed increase of V per step, relative to V(0)


class FlippedAdaptive(AdaptiveAllocator):
    """The adaptive law with the sign of Θ̂̇ flipped (a wrong law the test must catch): its kernel runs with −δ."""

    def kernel(self):
        spec = super().kernel()
        parameters = spec.parameters.copy()
        self.row.view(parameters, "gain")[:] = -self.gain
        return replace(spec, parameters=parameters)


def lyapunov_from_log(simulation, log, gain: float = GAIN) -> np.ndarray:
    """V from the logged errors, Θ̂ and true Λ, with the vehicle's m, J, B (independent of the run's own V)."""
    mass, inertia = simulation.vehicle.mass, simulation.vehicle.inertia
    b_inverse = pseudo_inverse(simulation.vehicle.allocation_matrix)  # B⁻¹ for six rotors
    rotors = b_inverse.shape[0]
    e2 = log.angular_velocity_error
    v0 = 0.5 * (
        (log.position_error**2).sum(1) + mass * (log.velocity_error**2).sum(1) + (log.attitude_error**2).sum(1)
        + np.einsum("ti,ij,tj->t", e2, inertia, e2)
    )
    theta = log.allocator_state.reshape(-1, rotors, 6)
    effectiveness = log.effectiveness
    ideal = (1.0 / effectiveness - 1.0)[:, :, None] * b_inverse[None]
    error = theta - ideal
    return v0 + np.einsum("ti,tij,tij->t", effectiveness, error, error) / (2 * gain)


def worst_increase(simulation, log, gain: float = GAIN) -> float:
    v = lyapunov_from_log(simulation, log, gain)
    return float(np.diff(v).max() / v[0])


def test_lyapunov_function_never_increases_after_the_fault() -> None:
    simulation, log = fly(scenario_from(SCENARIO))
    v = lyapunov_from_log(simulation, log)
    np.testing.assert_allclose(log.lyapunov, v, rtol=1e-9)  # the run's own V agrees with this computation
    assert np.diff(v).max() <= TOLERANCE * v[0]
    # Not vacuous: V really decreases, and the tracking part V₀ almost vanishes (Θ̃ need not: no persistent
    # excitation).
    assert v[-1] < 0.7 * v[0]
    assert log.lyapunov_baseline[-1] < 0.05 * log.lyapunov_baseline[0]


def test_the_thesis_cross_term_is_caught() -> None:
    simulation, log = fly(scenario_from(SCENARIO.replace("k4 = 0.05", 'k4 = 0.05\nattitude_cross_term = "thesis"')))
    assert worst_increase(simulation, log) > 2 * TOLERANCE


def test_a_flipped_update_law_is_caught() -> None:
    # So wrong that the run diverges within a fraction of a second; V over what was logged must show it.
    simulation, log = fly(scenario_from(SCENARIO), allocator_class=FlippedAdaptive, gain=GAIN, must_complete=False)
    assert worst_increase(simulation, log) > 2 * TOLERANCE


def baseline_rate_mismatch(text: str) -> float:
    """Largest gap between the measured dV₀/dt and the design's −e_xᵀK₁e_x − e₁ᵀK₂e₁ − e_ηᵀK₃e_η − e₂ᵀK₄e₂,
    relative to the largest design rate (healthy vehicle, nominal allocation)."""
    _, log = fly(scenario_from(text))
    k1, k2, k3, k4 = 2.0, 8.0, 0.5, 0.05
    rate = -(k1 * (log.position_error**2).sum(1) + k2 * (log.velocity_error**2).sum(1)
             + k3 * (log.attitude_error**2).sum(1) + k4 * (log.angular_velocity_error**2).sum(1))
    measured = np.diff(log.lyapunov_baseline) / np.diff(log.time)
    return float(np.abs(measured - 0.5 * (rate[1:] + rate[:-1])).max() / np.abs(rate).max())


HEALTHY = SCENARIO.replace('type = "adaptive"', 'type = "nominal"').split("[[faults]]")[0]


def test_baseline_lyapunov_rate_matches_the_backstepping_design() -> None:
    assert baseline_rate_mismatch(HEALTHY) < 1e-2  # measured 3e-3: zero-order hold at 1 kHz
    thesis = HEALTHY.replace("k4 = 0.05", 'k4 = 0.05\nattitude_cross_term = "thesis"')
    assert baseline_rate_mismatch(thesis) > 3e-2  # measured 7.5e-2


SPINNING = HEALTHY.replace(
    "attitude_deg = [28.6478897565, 68.7549354157, 0.0]   # (0.5, 1.2, 0) rad",
    "attitude_deg = [10.0, 20.0, 0.0]\nangular_velocity = [4.0, -3.0, 12.0]",
) + '[attitude]\ntype = "lissajous"\namplitude_deg = [20.0, 20.0, 90.0]\nfrequency = [1.0, 0.7, 0.5]\n'


def test_baseline_lyapunov_rate_holds_for_a_spinning_vehicle() -> None:
    # A fast spin that the attitude reference keeps from settling: ω × Jω is large, and e₂ = u₂ − ω is not
    # parallel to ω (ωᵀ(ω × Jω) = 0, so a vehicle left to spin alone would not show the term in V̇₀).
    assert "angular_velocity" in SPINNING
    assert baseline_rate_mismatch(SPINNING) < 1e-2  # measured 2.1e-3; 7.3e-2 without ω × Jω in M_des


def test_a_higher_gain_needs_a_faster_loop() -> None:
    # δ = 2 with these weak gains: at 1 kHz the explicit update (δ|W|²dt ≈ 0.8) breaks the discrete-time
    # property (measured +1.8e-4·V(0) in one step); at 2 kHz V is non-increasing again.
    text = SCENARIO.replace(f"gain = {GAIN}", "gain = 2.0")
    fast = text.replace("[initial]", "[simulation]\ntimestep = 0.0005\ncontrol_rate = 2000\n[initial]")
    _, log = fly(scenario_from(fast))
    assert np.diff(log.lyapunov).max() <= TOLERANCE * log.lyapunov[0]
    _, log = fly(scenario_from(text))
    assert np.diff(log.lyapunov).max() > TOLERANCE * log.lyapunov[0]


def test_a_lower_gain_keeps_the_property() -> None:
    _, log = fly(scenario_from(SCENARIO.replace(f"gain = {GAIN}", "gain = 0.5")))
    assert np.diff(log.lyapunov).max() <= TOLERANCE * log.lyapunov[0]


#: The same flight on the redundant octorotor (B 6×8, B⁺ the pseudo-inverse: BB⁺ = I, so the proof carries over).
#: Its adaptation loop is about twice as stiff (heavier: |W|² × 1.6; eight columns in Bᵀξ), and at δ = 1 the explicit
#: Euler step of Θ̂ at 1 ms is no longer a faithful integration (V then grows even without a fault: measured);
#: δ = 0.25 keeps it well inside (at δ = 0.5 V rises by 3e-5·V(0) in one step near the end, at δ = 1 by 4e-3).
OCTOROTOR_GAIN = 0.25
OCTOROTOR = SCENARIO.replace("[vehicle]\n", '[vehicle]\nairframe = "tilted_octorotor"\n').replace(
    "effectiveness = [0.7, 0.8, 0.65, 0.75, 0.85, 0.7]", "effectiveness = [0.7, 0.8, 0.65, 0.75, 0.85, 0.7, 0.9, 0.6]"
).replace(f"gain = {GAIN}", f"gain = {OCTOROTOR_GAIN}")


@pytest.mark.slow
def test_lyapunov_function_never_increases_after_the_fault_on_an_octorotor() -> None:
    simulation, log = fly(scenario_from(OCTOROTOR))
    assert simulation.vehicle.rotor_count == 8 and log.allocator_state.shape[1] == 48
    v = lyapunov_from_log(simulation, log, OCTOROTOR_GAIN)
    np.testing.assert_allclose(log.lyapunov, v, rtol=1e-9)
    assert np.diff(v).max() <= TOLERANCE * v[0]
    assert v[-1] < 0.7 * v[0]
    assert log.lyapunov_baseline[-1] < 0.05 * log.lyapunov_baseline[0]
    flipped = fly(scenario_from(OCTOROTOR), allocator_class=FlippedAdaptive, gain=OCTOROTOR_GAIN,
                  must_complete=False)
    assert worst_increase(*flipped, OCTOROTOR_GAIN) > 2 * TOLERANCE
