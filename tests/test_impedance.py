"""The thesis's first attempt (its Appendix A.1): the adaptive allocation on a spatial impedance controller, whose
Lyapunov derivative is only negative semi-definite. The law against its definition, V non-increasing on a set
point, and the behaviour the thesis describes, stated as the numbers the shipped scenarios measure."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import KeepLog, scenario_from
from numba import njit

from hexarotor.control.attitude_references import rotation_from_euler_angles, rotation_from_quaternion
from hexarotor.controllers.impedance import ImpedanceController, ImpedanceGains, impedance_kernel
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import build_model

VEHICLE = read_vehicle(build_model())
RNG = np.random.default_rng(3)


@pytest.mark.parametrize("compensation", [True, False])
def test_the_law_is_its_definition(compensation: bool) -> None:
    gains = ImpedanceGains(kp=(15.0, 17.0, 19.0), kd=(10.0, 12.0, 14.0), kr=4.0, kw=(0.5, 0.6, 0.7))
    controller = ImpedanceController(VEHICLE.mass, VEHICLE.inertia, gains, compensation, VEHICLE.gravity)
    m, g, j = VEHICLE.mass, VEHICLE.gravity, VEHICLE.inertia
    kp, kd, kw = (np.asarray(k) for k in (gains.kp, gains.kd, gains.kw))
    for _ in range(20):
        r = rotation_from_quaternion(tuple(RNG.normal(size=4)))
        rd = rotation_from_quaternion(tuple(RNG.normal(size=4)))
        state = np.concatenate([RNG.normal(size=6), np.full(3, np.nan), RNG.normal(size=3)])
        reference = np.concatenate([RNG.normal(size=18), rd.ravel(), RNG.normal(size=6)])
        wrench, xi, errors = np.empty(6), np.empty(6), np.empty(12)
        v0 = controller.compute(state, r, reference, wrench, xi, errors)
        e_x, e_v = reference[0:3] - state[0:3], reference[3:6] - state[3:6]
        s = 0.5 * (rd.T @ r - r.T @ rd)
        e_r = np.array([s[2, 1], s[0, 2], s[1, 0]])
        e_w = r.T @ rd @ reference[27:30] - state[9:12]
        gamma = 1.0 if compensation else 0.0
        force = r.T @ (kp * e_x + kd * e_v + gamma * m * g * np.array([0.0, 0.0, 1.0]))
        np.testing.assert_allclose(wrench, np.concatenate([force, -gains.kr * e_r + kw * e_w]), atol=1e-12)
        np.testing.assert_allclose(xi, np.concatenate([r.T @ e_v, e_w]), atol=1e-12)
        np.testing.assert_allclose(errors, np.concatenate([e_x, e_v, e_r, e_w]), atol=1e-12)
        psi = 0.5 * np.trace(np.eye(3) - rd.T @ r)
        expected = (0.5 * e_x @ (kp * e_x) + 0.5 * m * e_v @ e_v - (1.0 - gamma) * m * g * e_x[2]
                    + gains.kr * psi + 0.5 * e_w @ j @ e_w)
        assert v0 == pytest.approx(expected, rel=1e-12)


# Ideal actuators, a set point 1 m away, a tilted start and a constant fault from t = 0: V̇ = −e_vᵀK_de_v −
# e_wᵀK_We_w ≤ 0 with the adaptive law, with and without gravity compensation.
SET_POINT = """
duration = 6.0
[vehicle]
motor_time_constant = 0.0
thrust_limits = false
[initial]
position = [1.0, -0.5, 1.5]
attitude_deg = [30.0, -20.0, 40.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[controller]
type = "impedance"
gravity_compensation = COMPENSATION
[allocation]
type = "adaptive"
gain = 1.0
[[faults]]
rotors = "all"
effectiveness = [0.7, 0.8, 0.65, 0.75, 0.85, 0.7]
start = 0.0
"""


@njit(cache=True)
def world_frame_signal_kernel(state, rotation, reference, p, wrench_out, xi_out, errors_out):
    """The impedance law with ξ_F = e_v left in the world frame (Rᵀ dropped): a wrong signal V must expose."""
    v0 = impedance_kernel(state, rotation, reference, p, wrench_out, xi_out, errors_out)
    for i in range(3):
        xi_out[i] = errors_out[3 + i]
    return v0


class WorldFrameSignal(ImpedanceController):
    def kernel(self) -> KernelSpec:
        return KernelSpec(world_frame_signal_kernel, self.parameters())


def set_point_flight(compensation: str, wrong_signal: bool = False, faster: bool = False):
    text = SET_POINT.replace("COMPENSATION", compensation)
    if faster:
        text = text.replace("[initial]", "[simulation]\ntimestep = 0.0002\ncontrol_rate = 5000\n[initial]")
    simulation = build_simulation(scenario_from(text))
    if wrong_signal:
        c = simulation.controller
        simulation = replace(simulation, controller=WorldFrameSignal(c.mass, c.inertia, c.gains,
                                                                     c.gravity_compensation, c.gravity))
    keep = KeepLog()
    assert simulation.run([keep]).status == "completed" or wrong_signal
    return simulation, keep.log


@pytest.mark.slow
@pytest.mark.parametrize("compensation", ["true", "false"])
def test_on_a_set_point_the_full_lyapunov_function_never_increases(compensation: str) -> None:
    simulation, log = set_point_flight(compensation)
    m, g, j = simulation.vehicle.mass, simulation.vehicle.gravity, simulation.vehicle.inertia
    rotations = np.array([rotation_from_euler_angles(eta) for eta in log.attitude])
    psi = 0.5 * (3.0 - np.einsum("tij,tij->t", log.reference_rotation.reshape(-1, 3, 3), rotations))
    e_x, e_v, e_w = log.reference_position - log.position, -log.velocity, log.angular_velocity_error
    gamma = 1.0 if compensation == "true" else 0.0
    v0 = (0.5 * 17.0 * (e_x**2).sum(1) + 0.5 * m * (e_v**2).sum(1) - (1.0 - gamma) * m * g * e_x[:, 2]
          + 4.6 * psi + 0.5 * np.einsum("ti,ij,tj->t", e_w, j, e_w))
    np.testing.assert_allclose(log.lyapunov_baseline, v0, rtol=1e-9, atol=1e-12)
    v = log.lyapunov
    worst = np.diff(v).max()
    assert worst <= 1e-5 * v[0]  # measured 3.5e-6 V(0) with compensation, 2.9e-6 V(0) without
    assert log.lyapunov_baseline[-1] < log.lyapunov_baseline[0] - 0.5  # not vacuous: V₀ falls (0.79, 3.6)
    _, faster = set_point_flight(compensation, faster=True)
    assert np.diff(faster.lyapunov).max() < 0.1 * worst  # what rises is the discretisation: it falls as dt²


@pytest.mark.slow
def test_a_wrong_adaptation_signal_is_caught_by_the_impedance_lyapunov_function() -> None:
    _, log = set_point_flight("true", wrong_signal=True)
    assert np.diff(log.lyapunov).max() > 2e-5 * log.lyapunov[0]


def flown(name: str, allocation: str) -> tuple:
    keep = KeepLog()
    simulation = build_simulation(load_scenario(name).with_allocation(allocation))
    result = simulation.run([keep])
    assert result.status == "completed"
    return simulation, keep.log


@pytest.mark.slow
def test_with_gravity_compensation_the_adaptive_law_stops_short_of_the_set_point_without_any_fault() -> None:
    """The thesis: "adaptation has to work only if there is failure, otherwise the drone will end up hovering in its
    place". Measured: the nominal allocation reaches the set point, the adaptive law stops 0.81 m short and hovers
    there, its Θ̂ having cancelled the spring K_p e_x."""
    _, nominal = flown("impedance_setpoint", "nominal")
    _, adaptive = flown("impedance_setpoint", "adaptive")
    assert np.linalg.norm(nominal.position_error[-1]) < 1e-3
    short = np.linalg.norm(adaptive.position_error[-1])
    assert 0.7 < short < 0.9
    assert np.linalg.norm(adaptive.velocity[-1]) < 1e-3  # at rest: hovering in place
    assert adaptive.adaptation_norm[-1] > 0.3  # the law adapted, though nothing failed
    assert (adaptive.effectiveness == 1.0).all()  # no fault


def test_without_gravity_compensation_the_command_shrinks_but_the_delivered_wrench_holds_the_weight() -> None:
    """The thesis says the actual wrench tends to zero. Measured: what tends to zero is the command's share of the
    weight — the delivered force stays m g, as hover needs — while the nominal allocation sags m g / K_p."""
    simulation, nominal = flown("impedance_no_gravity", "nominal")
    _, adaptive = flown("impedance_no_gravity", "adaptive")
    weight = simulation.vehicle.mass * simulation.vehicle.gravity
    before_fault = np.searchsorted(nominal.time, 10.0) - 1
    assert nominal.position_error[before_fault, 2] == pytest.approx(weight / 17.0, abs=1e-3)  # the sag
    assert np.linalg.norm(adaptive.wrench_desired[before_fault]) < 0.7 * weight
    assert np.linalg.norm(adaptive.wrench_delivered[before_fault]) == pytest.approx(weight, rel=1e-3)
    assert np.linalg.norm(adaptive.velocity[before_fault]) < 1e-3
    assert np.linalg.norm(adaptive.position_error[-1]) < 0.6 * np.linalg.norm(nominal.position_error[-1])
