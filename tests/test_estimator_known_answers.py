"""Known answers for every estimator, guard and threshold of the allocators (issue 23, item 12), each computed
here by hand in plain NumPy from the documented law and compared with one call (or a short sequence of calls) of
the kernel: the robust law's projection (its ball, the bound it holds by itself where it acts, one projected step),
dead zone and fallback average; the wrench observer's step; one RLS step (the normalised recursion, the forgetting
and the trace cap), its initial values, warm-up and clipped estimate; fdi's count of declared rotors at
max_failures, its threshold, delay, timer reset, warm-up and judged thrust; the constrained allocation's lost
effectiveness; one step of the diagonal and of the thesis's law; the relaxed hover's switch, spin-up test and
position latch."""

import math

import numpy as np
import pytest

from hexarotor.controllers.allocation import AdaptiveAllocator
from hexarotor.controllers.allocation.constrained import ConstrainedAllocator, constrained_thrust
from hexarotor.controllers.allocation.diagonal import DiagonalAdaptiveAllocator
from hexarotor.controllers.allocation.fdi import DetectorSettings, FdiAllocator, declared_at, detect_failures
from hexarotor.controllers.allocation.fdi_relaxed_hover import FdiRelaxedHoverAllocator
from hexarotor.controllers.allocation.rls import EstimatorSettings, RlsAllocator, rls_estimate
from hexarotor.controllers.allocation.robust import (
    FALLEN_BACK,
    PROJECTION_TOLERANCE,
    RobustAdaptiveAllocator,
    RobustModifications,
)
from hexarotor.controllers.allocation.robust import ROW as ROBUST_ROW
from hexarotor.controllers.allocation.wrench_observer import (
    MOTOR,
    clock_at,
    command_at,
    motor_filtered_at,
    observe_wrench,
    observer_parameters,
)
from hexarotor.controllers.relaxed_hover import design
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.airframe import load_airframe
from hexarotor.vehicle.model import VehicleOverrides, build_model

VEHICLE = read_vehicle(build_model())
B = VEHICLE.allocation_matrix
INVERSE = np.linalg.inv(B)
MASS, INERTIA, GRAVITY = VEHICLE.mass, np.asarray(VEHICLE.inertia, dtype=float), VEHICLE.gravity
LOW, HIGH = VEHICLE.thrust_min, VEHICLE.thrust_max
WEIGHTS = np.array([1.0, 1.0, 1.0, 4.0, 4.0, 0.4])
#: Motor lags (s) with the guards' cases: none (0) and shorter than a 1 ms step (its factor held at 1).
MOTOR_LAGS = np.array([0.02, 0.05, 0.0, 0.0005, 0.03, 0.02])
#: Equal thrusts that hold the healthy vehicle in hover: B·h = (0, 0, m g, 0, 0, 0).
HOVER_EACH = MASS * GRAVITY / B[2].sum()
E3 = np.array([0.0, 0.0, 1.0])
EPSILON = 0.1  # the projection's tolerance, as documented


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(ψ) Ry(θ) Rx(φ), body to world, from its three factors."""
    c, s = math.cos, math.sin
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c(phi), -s(phi)], [0.0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0.0, s(theta)], [0.0, 1.0, 0.0], [-s(theta), 0.0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0.0], [s(psi), c(psi), 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


# --- robust adaptive allocation -------------------------------------------------------------------------------


def robust(gain: float = 0.5, **modifications) -> RobustAdaptiveAllocator:
    return RobustAdaptiveAllocator(B, gain, RobustModifications(**modifications), LOW, HIGH)


def ball(min_effectiveness: float) -> tuple[np.ndarray, np.ndarray]:
    """The projection's ball per row: centre (c/2) rowᵢ(B⁻¹), radius (c/2) |rowᵢ(B⁻¹)| √(1+ε), c = 1/Λ_min − 1."""
    c = 1.0 / min_effectiveness - 1.0
    return 0.5 * c * INVERSE, 0.5 * c * np.linalg.norm(INVERSE, axis=1) * math.sqrt(1.0 + EPSILON)


def run_kernel(spec, parameters, state, wrench, xi, dt, measured=None, rotors=6):
    thrust, estimate = np.empty(rotors), np.empty(rotors)
    spec.function(wrench, xi, dt, parameters, state, np.ones(rotors), np.zeros(12) if measured is None else measured,
                  thrust, estimate)
    return thrust, estimate


def test_the_projection_ball_is_the_stated_one_and_holds_every_ideal_row() -> None:
    assert PROJECTION_TOLERANCE == EPSILON
    allocator = robust(projection_min_effectiveness=0.25)
    centre, radius = ball(0.25)
    assert allocator.projection_span() == pytest.approx(3.0, rel=1e-15)
    np.testing.assert_allclose(allocator.projection_radius(), radius, rtol=1e-15)
    for effectiveness in np.linspace(0.25, 1.0, 16):  # θ*ᵢ = (1/Λ − 1) rowᵢ(B⁻¹): in the inner ball
        ideal = (1.0 / effectiveness - 1.0) * INVERSE
        assert (np.linalg.norm(ideal - centre, axis=1) <= radius / math.sqrt(1.0 + EPSILON) * (1 + 1e-12)).all()


def test_the_projection_alone_holds_the_bound_under_a_constant_outward_push() -> None:
    """Row 1 pushed straight outwards, η = 0.02 r per step: by hand ρ ← ρ + η (1 − min(f, 1)) where
    f = ((1+ε)ρ² − r²)/(ε r²) > 0 (the band r/√(1+ε) < ρ ≤ r), ρ + η elsewhere. Inside the band the operator slows
    the row down so that it never reaches the bound r itself (the hard bound never acts). With the band outside
    the ball (f = 0 at r, 1 at r√(1+ε)) the row would run on to r√(1+ε) but for the hard bound, which stops it at
    r: that is not the answer."""
    gain, dt = 0.5, 0.001
    allocator = robust(gain, projection_min_effectiveness=0.5)
    spec = allocator.kernel()
    p, state = spec.parameters, spec.state
    centre, radius = ball(0.5)
    r = radius[0]
    wrench = np.array([1.0, -2.0, 20.0, 0.3, -0.2, 0.1])
    unit = wrench / np.linalg.norm(wrench)
    eta = 0.02 * r
    xi = np.linalg.solve(B.T, np.eye(6)[0]) * eta / (gain * dt * np.linalg.norm(wrench))  # Bᵀξ = β e₁
    theta = state.reshape(6, 6)
    theta[0] = centre[0] + 0.5 * r * unit
    rho = 0.5 * r
    inner = r / math.sqrt(1.0 + EPSILON)
    largest = 0.0
    for _ in range(40):
        run_kernel(spec, p, state, wrench, xi, dt)
        f = ((1.0 + EPSILON) * rho * rho - r * r) / (EPSILON * r * r)
        rho = min(rho + eta * (1.0 - min(f, 1.0)) if f > 0.0 else rho + eta, r)
        d = theta[0] - centre[0]
        np.testing.assert_allclose(d, rho * unit, rtol=1e-11, atol=1e-14 * r)
        largest = max(largest, np.linalg.norm(d))
    assert largest > inner  # the projection acted …
    assert largest < r * (1.0 - 1e-6)  # … and held the bound by itself: ‖θ̂₁ − c₁‖ < r
    np.testing.assert_allclose(theta[1:], 0.0, atol=1e-12)  # Bᵀξ = 0 on the other rows


def projected_step(theta, centre, radius, y):
    """One row's step by hand: θ + y − min(f, 1) (y·d) d/|d|² where f > 0 and y points outwards, then the hard bound
    |θ − centre| ≤ r."""
    d = theta - centre
    f = ((1.0 + EPSILON) * (d @ d) - radius ** 2) / (EPSILON * radius ** 2)
    out = theta + y
    if f > 0.0 and y @ d > 0.0:
        out = out - min(f, 1.0) * (y @ d) / (d @ d) * d
    e = out - centre
    if np.linalg.norm(e) > radius:
        out = centre + radius * e / np.linalg.norm(e)
    return out


def test_one_robust_step_is_the_projected_law_with_leakage_computed_by_hand() -> None:
    """Rows placed in every case: in the band pushed out (0, 4) and in (1), outside the ball (2, f > 1), in the
    inner ball (3), at the centre (5); σ- and e-modification on, so the step the projection tests is
    y = δ dt (Bᵀξ)ᵢ W − (σ dt + δ dt μ |ξ|) θ̂ᵢ."""
    gain, dt, sigma, mu = 0.5, 0.002, 0.3, 0.5
    allocator = robust(gain, projection_min_effectiveness=0.4, leakage=sigma, e_modification=mu)
    spec = allocator.kernel()
    p, state = spec.parameters, spec.state
    centre, radius = ball(0.4)
    rng = np.random.default_rng(23)
    wrench = np.array([0.8, -0.5, 19.0, 0.2, -0.1, 0.05])
    xi = np.linalg.solve(B.T, [0.5, -0.4, 0.6, 0.45, -0.55, 0.5])  # Bᵀξ: each row's gradient above its leak
    rate = gain * dt
    leak = sigma * dt + rate * mu * np.linalg.norm(xi)
    b_xi = B.T @ xi
    theta = np.empty((6, 6))
    for i, (fraction, outwards) in enumerate([(0.98, 1.0), (0.98, -1.0), (1.05, 1.0), (0.5, 1.0), (0.999, 1.0),
                                              (0.0, 1.0)]):
        step_at_centre = rate * b_xi[i] * wrench - leak * centre[i]
        direction = outwards * (step_at_centre + 0.3 * np.linalg.norm(step_at_centre) * rng.normal(size=6))
        theta[i] = centre[i] + fraction * radius[i] * direction / np.linalg.norm(direction)
    state[:] = theta.ravel()
    expected = np.empty((6, 6))
    cases = []
    for i in range(6):
        y = rate * b_xi[i] * wrench - leak * theta[i]
        d = theta[i] - centre[i]
        cases.append(y @ d > 0.0)
        expected[i] = projected_step(theta[i], centre[i], radius[i], y)
    assert cases[:5] == [True, False, True, True, True]  # the cases are the ones named
    thrust, estimate = run_kernel(spec, p, state, wrench, xi, dt)
    np.testing.assert_allclose(thrust, (INVERSE + theta) @ wrench, rtol=1e-12)
    np.testing.assert_allclose(estimate, 1.0 / np.diag((INVERSE + theta) @ B), rtol=1e-12)
    np.testing.assert_allclose(state.reshape(6, 6), expected, rtol=1e-12, atol=1e-15)
    assert np.linalg.norm(expected[2] - centre[2]) == pytest.approx(radius[2], rel=1e-12)  # the hard bound acted


def test_the_dead_zone_freezes_gradient_and_leakage_strictly_below_its_threshold() -> None:
    """|ξ| < ε_ξ: Θ̂ unchanged, leakage included; |ξ| = ε_ξ exactly: the law adapts."""
    gain, dt, sigma = 0.5, 0.001, 2.0
    allocator = robust(gain, dead_zone=0.5, leakage=sigma)
    spec = allocator.kernel()
    p, state = spec.parameters, spec.state
    theta = np.random.default_rng(5).normal(size=36) * 0.1
    state[:] = theta
    wrench = np.array([0.5, 0.2, 19.0, 0.1, -0.2, 0.05])
    run_kernel(spec, p, state, wrench, np.array([0.4999, 0.0, 0.0, 0.0, 0.0, 0.0]), dt)
    np.testing.assert_array_equal(state, theta)
    xi = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])  # |ξ| = 0.5 exactly
    run_kernel(spec, p, state, wrench, xi, dt)
    expected = theta.reshape(6, 6) + gain * dt * np.outer(B.T @ xi, wrench) - sigma * dt * theta.reshape(6, 6)
    np.testing.assert_allclose(state.reshape(6, 6), expected, rtol=1e-13, atol=1e-16)


def test_the_fallback_latches_and_resumes_at_the_steps_its_average_gives() -> None:
    """Rotor 1 asked for 12 N (limit 10): its recent saturated fraction is sₖ = 1 − (1 − dt/T)ᵏ, first above
    0.5 at k = 139 (dt = 1 ms, T = 0.2 s), when Θ̂ is zeroed; back within its limits it decays as s (1 − dt/T)ᵏ and
    adaptation resumes at the first step where it is at most resume_fraction. With dt > T the average's factor is
    held at 1: the fraction is the last step's (1, then 0), never beyond [0, 1]."""
    dt, time_constant = 0.001, 0.2
    allocator = robust(0.5, fallback_fraction=0.5, fallback_time=time_constant, resume_fraction=0.1)
    spec = allocator.kernel()
    p, state = spec.parameters, spec.state
    saturated, settings = ROBUST_ROW.view(p, "saturated"), ROBUST_ROW.view(p, "settings")
    theta = np.random.default_rng(7).normal(size=36) * 0.01
    state[:] = theta
    beyond, within = B @ np.array([12.0, 5, 5, 5, 5, 5]), B @ np.array([5.0, 4.5, 5.5, 5.2, 4.8, 5.1])
    a = dt / time_constant
    latch = math.ceil(math.log(0.5) / math.log(1.0 - a))
    assert latch == 139
    for k in range(1, latch + 1):
        run_kernel(spec, p, state, beyond, np.zeros(6), dt)
        np.testing.assert_allclose(saturated, [1.0 - (1.0 - a) ** k, 0, 0, 0, 0, 0], rtol=1e-12, atol=0.0)
        if k < latch:
            assert settings[FALLEN_BACK] == 0.0
            np.testing.assert_array_equal(state, theta)  # ξ = 0: nothing learnt, nothing lost
    assert settings[FALLEN_BACK] == 1.0 and not state.any()
    peak = 1.0 - (1.0 - a) ** latch
    resume = math.ceil(math.log(0.1 / peak) / math.log(1.0 - a))
    xi = np.array([0.1, -0.2, 0.3, 0.05, -0.1, 0.02])
    for k in range(1, resume + 1):
        run_kernel(spec, p, state, within, xi, dt)
        np.testing.assert_allclose(saturated[0], peak * (1.0 - a) ** k, rtol=1e-12)
        assert settings[FALLEN_BACK] == (0.0 if k == resume else 1.0)
        assert state.any() == (k == resume)
    slow = robust(0.5, fallback_fraction=0.5, fallback_time=time_constant, resume_fraction=0.1).kernel()
    p, state = slow.parameters, slow.state
    saturated, settings = ROBUST_ROW.view(p, "saturated"), ROBUST_ROW.view(p, "settings")
    run_kernel(slow, p, state, beyond, np.zeros(6), 0.5)
    np.testing.assert_array_equal(saturated, [1.0, 0, 0, 0, 0, 0])
    assert settings[FALLEN_BACK] == 1.0
    for _ in range(3):
        run_kernel(slow, p, state, within, np.zeros(6), 0.5)
        np.testing.assert_array_equal(saturated, np.zeros(6))
        assert settings[FALLEN_BACK] == 0.0


# --- the wrench observer --------------------------------------------------------------------------------------


def observed_by_hand(measured, velocity_filtered, rate_filtered, tau):
    """y = [Rᵀ m ((v − v_f)/τ + g e₃); J (ω − ω_f)/τ + ω × Jω]."""
    v, w = measured[3:6], measured[9:12]
    force = MASS * ((v - velocity_filtered) / tau + GRAVITY * E3)
    moment = INERTIA @ (w - rate_filtered) / tau + np.cross(w, INERTIA @ w)
    return np.concatenate([rotation(*measured[6:9]).T @ force, moment])


def test_the_observer_step_is_the_filtered_wrench_and_the_lagged_thrust_computed_by_hand() -> None:
    dt, tau = 0.001, 0.05
    p = observer_parameters(MASS, INERTIA, GRAVITY, tau, MOTOR_LAGS)
    rng = np.random.default_rng(31)
    s = np.zeros(clock_at(6) + 1)
    s[0:3], s[3:6] = rng.normal(size=3), rng.normal(size=3)
    motor, filtered, command = rng.uniform(2, 8, 6), rng.uniform(2, 8, 6), rng.uniform(0, 10, 6)
    s[MOTOR:MOTOR + 6], s[motor_filtered_at(6):motor_filtered_at(6) + 6] = motor, filtered
    s[command_at(6):command_at(6) + 6], s[clock_at(6)] = command, 0.7
    measured = np.concatenate([rng.normal(size=3), [0.4, -0.3, 0.2], [0.3, -0.2, 2.5], [1.5, -0.8, 2.0]])
    before = s.copy()
    y = np.array(observe_wrench(dt, p, s, measured, 6))
    np.testing.assert_allclose(y, observed_by_hand(measured, before[0:3], before[3:6], tau), rtol=1e-12,
                               atol=1e-12)
    alpha = dt / tau
    factor = np.array([min(dt / lag, 1.0) if lag > 0.0 else 1.0 for lag in MOTOR_LAGS])
    assert factor[2] == factor[3] == 1.0  # the guards' cases: u = the command at once
    new_motor = motor + factor * (command - motor)
    np.testing.assert_allclose(s[MOTOR:MOTOR + 6], new_motor, rtol=1e-14)
    np.testing.assert_allclose(s[motor_filtered_at(6):motor_filtered_at(6) + 6],
                               filtered + alpha * (new_motor - filtered), rtol=1e-14)
    np.testing.assert_allclose(s[0:3], before[0:3] + alpha * (measured[3:6] - before[0:3]), rtol=1e-14)
    np.testing.assert_allclose(s[3:6], before[3:6] + alpha * (measured[9:12] - before[3:6]), rtol=1e-14)
    assert s[clock_at(6)] == pytest.approx(0.7 + dt, rel=1e-15)


# --- recursive least squares ----------------------------------------------------------------------------------


def rls_by_hand(estimate, covariance, regressor_thrust, y, growth, cap):
    """Six rows, one at a time: φ = row r of B diag(H[u]); K = Pφ/(1 + φᵀPφ); Λ̂ += K (y_r − φᵀΛ̂); P −= K (Pφ)ᵀ.
    Then P grows by e^(dt/T_f), or is scaled to the trace cap when that would pass it."""
    estimate, covariance = estimate.copy(), covariance.copy()
    for r in range(6):
        phi = B[r] * regressor_thrust
        p_phi = covariance @ phi
        k = p_phi / (1.0 + phi @ p_phi)
        estimate = estimate + k * (y[r] - phi @ estimate)
        covariance = covariance - np.outer(k, p_phi)
    trace = np.trace(covariance)
    return estimate, covariance * (growth if trace * growth <= cap else cap / trace)


RLS_SETTINGS = EstimatorSettings(filter_time=0.05, forgetting_time=0.2, initial_covariance=0.01, warm_up=0.25)


def rls_allocator(dt: float, settings: EstimatorSettings = RLS_SETTINGS) -> RlsAllocator:
    return RlsAllocator(B, WEIGHTS, LOW, HIGH, MASS, INERTIA, GRAVITY, MOTOR_LAGS, settings, dt)


@pytest.mark.parametrize("case", ["grows", "capped"])
def test_one_rls_step_is_the_normalised_recursion_computed_by_hand(case: str) -> None:
    """From a chosen P, Λ̂, filters and measured state (past the warm-up): Λ̂ and P after one step, to 1e-12.
    "grows": P well below the cap, forgetting grows it by e^(dt/T_f); "capped": P = P₀ I with a weak regressor,
    the trace is scaled back to the cap N P₀."""
    dt = 0.001
    spec = rls_allocator(dt).kernel()
    p, s = spec.parameters, spec.state
    rng = np.random.default_rng(17)
    p0, rotors = RLS_SETTINGS.initial_covariance, 6
    estimate_at, covariance_at = clock_at(rotors) + 1, clock_at(rotors) + 1 + rotors
    s[0:3], s[3:6] = rng.normal(size=3) * 0.2, rng.normal(size=3) * 0.5
    thrust = rng.uniform(3.0, 7.0, 6) if case == "grows" else np.full(6, 0.01)
    s[MOTOR:MOTOR + 6] = thrust
    s[motor_filtered_at(6):motor_filtered_at(6) + 6] = thrust
    s[command_at(6):command_at(6) + 6] = thrust + rng.uniform(-1.0, 1.0, 6) * (case == "grows")
    s[clock_at(6)] = 1.0
    estimate = np.array([0.9, 0.75, 1.0, 0.6, 0.95, 0.8])
    if case == "grows":
        a = rng.normal(size=(6, 6))
        covariance = 0.3 * p0 * (np.eye(6) + 0.1 * (a @ a.T) / 6)
    else:
        covariance = p0 * np.eye(6)
    s[estimate_at:estimate_at + 6], s[covariance_at:covariance_at + 36] = estimate, covariance.ravel()
    measured = np.concatenate([[0.0, 0.0, 1.0], [0.3, -0.2, 0.1], [0.1, -0.05, 0.4], [0.3, 0.2, -0.4]])
    y = observed_by_hand(measured, s[0:3].copy(), s[3:6].copy(), RLS_SETTINGS.filter_time)
    motor = thrust + np.array([min(dt / lag, 1.0) if lag > 0.0 else 1.0 for lag in MOTOR_LAGS]) * (
        s[command_at(6):command_at(6) + 6] - thrust)
    regressor = thrust + dt / RLS_SETTINGS.filter_time * (motor - thrust)
    growth, cap = math.exp(dt / RLS_SETTINGS.forgetting_time), rotors * p0
    expected_estimate, expected_covariance = rls_by_hand(estimate, covariance, regressor, y, growth, cap)
    rls_estimate(dt, p, s, measured, rotors)
    np.testing.assert_allclose(s[estimate_at:estimate_at + 6], expected_estimate, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(s[covariance_at:covariance_at + 36].reshape(6, 6), expected_covariance, rtol=1e-12,
                               atol=1e-14 * p0)
    trace = np.trace(expected_covariance)
    assert (trace < 0.5 * cap) if case == "grows" else trace == pytest.approx(cap, rel=1e-14)
    assert np.abs(expected_estimate - estimate).max() > 1e-6  # the step moved Λ̂: the comparison sees it


def test_rls_starts_from_one_and_p0_and_waits_for_its_warm_up() -> None:
    """From a zero state: Λ̂ = 1, P = P₀ I and no update while the clock is ≤ warm_up (5 steps of 10 ms for
    55 ms); the sixth step is the first update, from exactly those values (the observer's filters run by hand)."""
    dt = 0.01
    settings = EstimatorSettings(filter_time=0.05, forgetting_time=0.2, initial_covariance=0.01, warm_up=0.055)
    spec = rls_allocator(dt, settings).kernel()
    p, s = spec.parameters, spec.state
    estimate_at, covariance_at = clock_at(6) + 1, clock_at(6) + 7
    command = np.array([4.0, 5.0, 6.0, 5.5, 4.5, 5.0])
    s[command_at(6):command_at(6) + 6] = command
    measured = np.concatenate([[0.0, 0.0, 1.0], [0.2, -0.1, 0.05], [0.05, -0.02, 0.3], [0.1, 0.2, -0.3]])
    alpha = dt / settings.filter_time
    velocity_filtered, rate_filtered = measured[3:6].copy(), measured[9:12].copy()  # the filters start there
    motor, filtered = np.zeros(6), np.zeros(6)
    factor = np.array([min(dt / lag, 1.0) if lag > 0.0 else 1.0 for lag in MOTOR_LAGS])
    for k in range(1, 7):
        y = observed_by_hand(measured, velocity_filtered, rate_filtered, settings.filter_time)
        motor = motor + factor * (command - motor)
        filtered = filtered + alpha * (motor - filtered)
        velocity_filtered = velocity_filtered + alpha * (measured[3:6] - velocity_filtered)
        rate_filtered = rate_filtered + alpha * (measured[9:12] - rate_filtered)
        rls_estimate(dt, p, s, measured, 6)
        if k < 6:
            np.testing.assert_array_equal(s[estimate_at:estimate_at + 6], np.ones(6))
            np.testing.assert_array_equal(s[covariance_at:covariance_at + 36], 0.01 * np.eye(6).ravel())
    expected, covariance = rls_by_hand(np.ones(6), 0.01 * np.eye(6), filtered, y, math.exp(dt / 0.2), 0.06)
    np.testing.assert_allclose(s[estimate_at:estimate_at + 6], expected, rtol=1e-11)
    np.testing.assert_allclose(s[covariance_at:covariance_at + 36].reshape(6, 6), covariance, rtol=1e-11,
                               atol=1e-16)
    assert np.abs(expected - 1.0).max() > 1e-4


def test_rls_hands_the_allocation_its_estimate_clipped_to_0_1() -> None:
    spec = rls_allocator(0.001).kernel()
    p, s = spec.parameters, spec.state
    s[clock_at(6)] = 0.1  # started, within the warm-up: no update
    held = np.array([1.2, -0.1, 0.5, 1.0, 0.999, 1e-4])
    s[clock_at(6) + 1:clock_at(6) + 7] = held
    _, estimate = run_kernel(spec, p, s, np.array([0.0, 0.0, 19.6, 0.0, 0.0, 0.0]), np.zeros(6), 0.001)
    np.testing.assert_array_equal(estimate, [1.0, 0.0, 0.5, 1.0, 0.999, 1e-4])
    np.testing.assert_array_equal(s[clock_at(6) + 1:clock_at(6) + 7], held)  # the state keeps its own value


# --- detection and isolation ----------------------------------------------------------------------------------


def detector(**settings) -> tuple[np.ndarray, np.ndarray]:
    """fdi's parameter row and a state row whose clock has started (past any warm-up unless set to 0)."""
    values = {"threshold": 0.7, "delay": 0.1, "filter_time": 0.05, "warm_up": 0.25, "max_failures": 1} | settings
    spec = FdiAllocator(B, WEIGHTS, LOW, HIGH, MASS, INERTIA, GRAVITY, MOTOR_LAGS, DetectorSettings(**values)).kernel()
    spec.state[clock_at(6)] = 1.0
    return spec.parameters, spec.state


def observe(state: np.ndarray, y: np.ndarray, thrust: np.ndarray, tau: float = 0.05) -> None:
    """The observer's state for which its next step, at rest, level and not rotating, sees the wrench y with the
    filtered thrusts H[u] = `thrust` (u and the last command equal to it)."""
    for at in (MOTOR, motor_filtered_at(6), command_at(6)):
        state[at:at + 6] = thrust
    state[0:3] = -tau * (y[:3] / MASS - GRAVITY * E3)
    state[3:6] = -tau * np.linalg.solve(INERTIA, y[3:])


AT_REST = np.zeros(12)


def declared(state: np.ndarray) -> list[int]:
    flags = state[declared_at(6):declared_at(6) + 6]
    return [i for i in range(6) if flags[i] > 0.0]


def judge(p, state, effectiveness, thrust=None, dt=0.01) -> None:
    """One detection step in which the rotors deliver `thrust` (hover by default, 0 for those declared: the
    allocation no longer flies them) scaled by `effectiveness`."""
    if thrust is None:
        thrust = np.full(6, HOVER_EACH)
        thrust[declared(state)] = 0.0
    observe(state, B @ (thrust * effectiveness), thrust)
    detect_failures(dt, p, state, AT_REST, 6)


@pytest.mark.parametrize("max_failures", [0, 1, 2])
def test_fdi_declares_exactly_max_failures_when_more_rotors_look_failed(max_failures: int) -> None:
    """Rotors 1, 4 and 2 lost one after another (20 steps of 10 ms each, delay 40 ms): each fits its single-loss
    hypothesis exactly (d = 1) and is declared on the fourth step of its phase, until max_failures are declared;
    none after that, however long it looks failed."""
    p, state = detector(delay=0.04, max_failures=max_failures)
    order = [0, 3, 1]
    effectiveness = np.ones(6)
    for phase, rotor in enumerate(order):
        effectiveness[rotor] = 0.0
        for k in range(20):
            judge(p, state, effectiveness)
            if phase < max_failures:
                assert declared(state) == sorted(order[:phase + (k >= 3)]), (phase, k)
    assert declared(state) == sorted(order[:max_failures])
    assert len(declared(state)) == max_failures


def first_declared(p, state, losses) -> int | None:
    """The 1-based step at which rotor 3 is declared, its loss fraction per step given (others healthy)."""
    for k, loss in enumerate(losses, start=1):
        effectiveness = np.ones(6)
        effectiveness[2] = 1.0 - loss
        judge(p, state, effectiveness)
        if declared(state):
            assert declared(state) == [2]
            return k
    return None


def test_fdi_declares_after_exactly_its_delay_above_the_threshold_only() -> None:
    """Threshold 0.7, delay 0.1 s, 10 ms steps: a loss d = 0.69 is never declared (its timer stays 0); d = 0.71 is
    declared on the tenth step above the threshold (timer 0.1 s), not the ninth; one step below it resets the
    timer, so 9 + 1 + 10 steps."""
    p, state = detector()
    timers = clock_at(6) + 1
    assert first_declared(p, state, [0.69] * 100) is None
    assert not state[timers:timers + 6].any()
    p, state = detector()
    for k in range(1, 10):
        assert first_declared(p, state, [0.71]) is None
        np.testing.assert_allclose(state[timers + 2], 0.01 * k, rtol=1e-12)
    assert first_declared(p, state, [0.71]) == 1  # the tenth
    p, state = detector()
    assert first_declared(p, state, [0.71] * 9 + [0.0] + [0.71] * 10) == 20
    p, state = detector()
    assert first_declared(p, state, [1.0] * 9 + [0.5] + [1.0] * 10) == 20


def test_fdi_judges_nothing_before_its_warm_up() -> None:
    """From a zero state, warm-up 55 ms, delay 0, rotor 2 lost from the start: the clock passes the warm-up on
    the sixth 10 ms step, which declares it; the fifth does not."""
    p, state = detector(warm_up=0.055, delay=0.0)
    state[clock_at(6)] = 0.0
    effectiveness = np.ones(6)
    effectiveness[1] = 0.0
    for k in range(1, 7):
        judge(p, state, effectiveness)
        assert declared(state) == ([1] if k == 6 else []), k


def test_fdi_does_not_judge_a_rotor_below_the_judged_thrust() -> None:
    """A rotor lost while its filtered thrust is 0.15 N (below 0.2 N) explains nothing and is never declared;
    at 0.25 N the same loss is declared after the delay."""
    effectiveness = np.ones(6)
    effectiveness[4] = 0.0
    for low_thrust, found in ((0.15, []), (0.25, [4])):
        p, state = detector()
        thrust = np.full(6, HOVER_EACH)
        thrust[4] = low_thrust
        for _ in range(30):
            judge(p, state, effectiveness, thrust)
        assert declared(state) == found


# --- constrained allocation -------------------------------------------------------------------------------------


def test_constrained_holds_a_rotor_below_the_lost_effectiveness_at_its_limit_nearest_zero() -> None:
    """Λ̂₃ = 2e-3 (above 1e-3): the exact inverse λ = Λ̂⁻¹B⁻¹W, so W = B diag(Λ̂) λ* gives λ* back; Λ̂₃ = 5e-4
    (below): rotor 3 is held at T_min = 0.5 N, whatever W asks of it."""
    low = np.full(6, 0.5)
    p = ConstrainedAllocator(B, WEIGHTS, low, HIGH).kernel().parameters
    target = np.array([5.0, 4.0, 6.0, 5.5, 4.5, 5.0])
    for weak, held in ((2e-3, False), (5e-4, True)):
        estimate = np.array([1.0, 0.9, weak, 1.0, 0.8, 1.0])
        thrust = np.empty(6)
        constrained_thrust(p, estimate, B @ (estimate * target), thrust)
        if held:
            assert thrust[2] == 0.5
            assert (thrust >= low).all() and (thrust <= HIGH).all()
        else:
            np.testing.assert_allclose(thrust, target, rtol=1e-9)


# --- the direct laws --------------------------------------------------------------------------------------------


def test_one_diagonal_step_and_one_adaptive_step_computed_by_hand() -> None:
    """Diagonal: λ₀ = B⁻¹W, λ = (1 + d̂) λ₀, Λ̂ = 1/(1 + d̂) of the d̂ before the step, d̂ += δ dt λ₀ (Bᵀξ). The thesis's
    law: λ = (B⁻¹ + Θ̂)W, Λ̂ᵢ = 1/((B⁻¹ + Θ̂)B)ᵢᵢ, Θ̂ += δ dt (Bᵀξ) Wᵀ."""
    rng = np.random.default_rng(41)
    gain, dt = 0.7, 0.002
    wrench = np.array([0.4, -0.3, 19.0, 0.1, 0.2, -0.05])
    xi = rng.normal(size=6) * 0.2
    spec = DiagonalAdaptiveAllocator(B, gain).kernel()
    correction = rng.uniform(-0.2, 0.5, 6)
    spec.state[:] = correction
    thrust, estimate = run_kernel(spec, spec.parameters, spec.state, wrench, xi, dt)
    nominal = INVERSE @ wrench
    np.testing.assert_allclose(thrust, (1.0 + correction) * nominal, rtol=1e-13)
    np.testing.assert_allclose(estimate, 1.0 / (1.0 + correction), rtol=1e-15)
    np.testing.assert_allclose(spec.state, correction + gain * dt * nominal * (B.T @ xi), rtol=1e-13)
    adaptive = AdaptiveAllocator(B, gain)
    theta = rng.normal(size=(6, 6)) * 0.05
    adaptive.theta[:] = theta
    thrust, estimate = np.empty(6), np.empty(6)
    adaptive.allocate(wrench, xi, dt, thrust, estimate)
    np.testing.assert_allclose(thrust, (INVERSE + theta) @ wrench, rtol=1e-13)
    np.testing.assert_allclose(estimate, 1.0 / np.diag((INVERSE + theta) @ B), rtol=1e-13)
    np.testing.assert_allclose(adaptive.theta, theta + gain * dt * np.outer(B.T @ xi, wrench), rtol=1e-13,
                               atol=1e-17)


# --- fdi with the relaxed hover ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quadrotor():
    """The hummingbird quadrotor with fdi_relaxed_hover, the relaxed hover designed for rotor 4 only."""
    vehicle = read_vehicle(build_model(VehicleOverrides(), load_airframe("hummingbird_quadrotor")))
    hover = design(vehicle.allocation_matrix, (3,), vehicle.mass, vehicle.inertia, vehicle.angular_damping,
                   vehicle.gravity, vehicle.thrust_min, vehicle.thrust_max)
    assert hover is not None
    allocator = FdiRelaxedHoverAllocator(vehicle.allocation_matrix, WEIGHTS, vehicle.thrust_min, vehicle.thrust_max,
                                         vehicle.mass, vehicle.inertia, vehicle.gravity,
                                         np.zeros(4), DetectorSettings(max_failures=2), [None, None, None, hover],
                                         2.0, 1.5)
    return vehicle, hover, allocator


def relaxed_step(allocator, state, measured):
    spec = allocator.kernel()
    p = spec.parameters
    thrust, estimate = np.empty(4), np.empty(4)
    wrench = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    spec.function(wrench, np.zeros(6), 0.002, p, state, np.ones(4), measured, thrust, estimate)
    return thrust, estimate


def test_the_relaxed_hover_takes_over_only_when_one_rotor_with_a_design_is_declared(quadrotor) -> None:
    """Declared (flags set; every filtered thrust 0, so nothing more is judged): rotor 4 alone, which has a design, is
    the relaxed mode (the spin-up: Λ̂ 0 for rotor 4 only, rotor 4 off); rotor 2 alone (no design) and rotors 2 and 4
    together are fdi's constrained allocation without them."""
    _, _, allocator = quadrotor
    flags, hold = declared_at(4), declared_at(4) + 4
    measured = np.concatenate([[0.3, -0.2, 1.0], np.zeros(9)])
    for lost, relaxed in (((3,), True), ((1,), False), ((1, 3), False)):
        state = allocator.kernel().state
        state[clock_at(4)] = 1.0
        state[flags + np.array(lost)] = 1.0  # H[u] = 0: no rotor can be judged, nothing more is declared
        _, estimate = relaxed_step(allocator, state, measured)
        expected = np.ones(4)
        expected[list(lost)] = 0.0
        np.testing.assert_array_equal(estimate, expected)
        assert state[hold + 3] == (1.0 if relaxed else 0.0)  # the relaxed mode latched the position
        if relaxed:
            np.testing.assert_array_equal(state[hold:hold + 3], measured[:3])


def test_the_spin_up_ends_at_half_the_design_spin_in_its_sense_and_the_position_stays_latched(quadrotor) -> None:
    """Ω = s ω̄ n̄: s = 0.49 keeps spinning up, s = 0.51 ends it (latched), s = −0.6 (the wrong sense) keeps spinning
    up; the position held is the one of the first relaxed step, not the vehicle's later one."""
    _, hover, allocator = quadrotor
    flags, hold = declared_at(4), declared_at(4) + 4
    for spin, spun_up in ((0.49, 0.0), (0.51, 1.0), (-0.6, 0.0)):
        state = allocator.kernel().state
        state[clock_at(4)] = 1.0
        state[flags + 3] = 1.0
        first = np.concatenate([[0.1, 0.2, 1.0], np.zeros(6), spin * hover.rate * hover.axis])
        relaxed_step(allocator, state, first)
        assert state[hold + 4] == spun_up, spin
        later = first.copy()
        later[:3] = [0.5, -0.4, 1.3]
        relaxed_step(allocator, state, later)
        np.testing.assert_array_equal(state[hold:hold + 3], first[:3])


def test_a_threshold_that_could_never_be_exceeded_is_refused(tmp_path, capsys) -> None:
    """A total loss fits d = 1, never more, and a rotor is declared when d is above the threshold: threshold 1
    would never declare anything (found by this file's fdi tests), so it is refused, in the file and in the API."""
    from hexarotor.cli.main import main

    with pytest.raises(ValueError, match=r"threshold must be in \(0, 1\)"):
        DetectorSettings(threshold=1.0)
    path = tmp_path / "s.toml"
    path.write_text('duration = 0.1\n[reference]\ntype = "hover"\n[allocation]\ntype = "fdi"\nthreshold = 1.0\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "allocation.threshold" in err and "in (0, 1)" in err, err


def test_with_the_imu_the_observed_force_is_the_filtered_specific_force_and_agrees_with_the_velocity_path() -> None:
    """measured[12:15] (the IMU's specific force f at the centre of mass, body frame) with measured[15] = 1: the
    force is m H[f] (one filter step by hand), and on a flight of constant acceleration a at a fixed tilted attitude
    both paths settle to the same m Rᵀ (a + g e₃) (f = Rᵀ (a + g e₃)); the moment is the gyro path's either way."""
    dt, tau = 0.001, 0.05
    p = observer_parameters(MASS, INERTIA, GRAVITY, tau, MOTOR_LAGS)
    angles = np.array([0.3, -0.2, 1.1])
    r = rotation(*angles)
    a = np.array([0.7, -0.4, 0.9])
    f = r.T @ (a + GRAVITY * E3)
    rates = np.array([0.2, -0.1, 0.3])
    s_velocity, s_inertial = np.zeros(clock_at(6) + 1), np.zeros(clock_at(6) + 1)
    for k in range(2000):
        velocity = a * k * dt
        state = np.concatenate([np.zeros(3), velocity, angles, rates])
        y_velocity = np.array(observe_wrench(dt, p, s_velocity, state, 6))
        before = s_inertial[0:3].copy()
        # a force that jumps at 0.5 s and back at 1 s: the filter's own step response, then back to f
        now = f * (1.5 if 500 <= k < 1000 else 1.0)
        y_inertial = np.array(observe_wrench(dt, p, s_inertial, np.concatenate([state, now, [1.0]]), 6))
        if k in (5, 501, 1003):  # one step by hand: H[f] ← H[f] + (dt/τ)(f − H[f]), y = m H[f]
            np.testing.assert_allclose(y_inertial[:3], MASS * (before + dt / tau * (now - before)), rtol=1e-13)
        if k == 999:  # the step response of H: 1 − e^(−t/τ) of the jump after 0.5 s (discretised: (1 − dt/τ)^n)
            np.testing.assert_allclose(y_inertial[:3], MASS * f * (1.5 - 0.5 * (1 - dt / tau) ** 500), rtol=1e-12)
    np.testing.assert_allclose(y_inertial[:3], MASS * f, rtol=1e-9)
    np.testing.assert_allclose(y_velocity[:3], MASS * f, rtol=1e-6)  # (its filter's transient: e^(−2 s / τ))
    np.testing.assert_allclose(y_inertial[3:], y_velocity[3:], rtol=1e-12)
