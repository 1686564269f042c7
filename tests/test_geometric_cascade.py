"""The cascade geometric controller for flat vehicles (Lee, Leok & McClamroch 2010): Ω_c is the rate of R_c along
the model's motion (finite differences), the moments make the attitude error dynamics Lee et al.'s, its Lyapunov
function computed independently from the log agrees with the kernel's and does not increase along MuJoCo's motion
with the adaptive allocation after a fault (a wrong adaptation signal is caught), and it is the default for flat
airframes, refused by nothing, while the fully actuated controllers refuse flat ones."""

import math

import mujoco
import numpy as np
import pytest
from conftest import fly, scenario_from
from scipy.linalg import expm

from hexarotor.controllers.geometric_cascade import (
    C1,
    C2,
    KR,
    KV,
    KW,
    KX,
    GeometricCascadeController,
    commanded_attitude,
    geometric_cascade_kernel,
)
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.schema import ScenarioError
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.airframe import load_airframe
from hexarotor.vehicle.model import VehicleOverrides, build_model

RNG = np.random.default_rng(2010)


def hat(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def random_rotation(scale: float = 0.4) -> np.ndarray:
    return expm(hat(RNG.normal(0.0, scale, 3)))


@pytest.fixture(scope="module")
def quadrotor():
    model = build_model(VehicleOverrides(motor_time_constant=0.0, thrust_limits=False), load_airframe("quadrotor_x"))
    vehicle = read_vehicle(model)
    return model, vehicle, GeometricCascadeController(vehicle.mass, vehicle.inertia)


def random_case():
    state = np.concatenate([RNG.normal(0, 0.5, 3), RNG.normal(0, 0.5, 3), np.full(3, np.nan), RNG.normal(0, 1, 3)])
    reference = np.zeros(33)
    reference[0:9] = RNG.normal(0, 0.5, 9)  # X_d, Ẋ_d, Ẍ_d (constant acceleration)
    reference[18:27] = expm(hat(np.array([0.0, 0.0, RNG.uniform(-3, 3)]))).ravel()  # a heading
    reference[27:30] = [0.0, 0.0, RNG.normal(0, 0.5)]  # yaw rate
    return state, random_rotation(), reference


@pytest.mark.parametrize("case", range(10))
def test_the_commanded_rate_is_the_rate_of_the_commanded_attitude(quadrotor, case: int) -> None:
    """d/ds R_c(s) at 0 = R_c Ω̂_c, by central differences, with the state moving as the model says (thrust f R e₃
    with the f of this instant, no disturbance), the reference at constant acceleration and yaw rate."""
    _, vehicle, controller = quadrotor
    p = controller.parameters()
    state, rotation, reference = random_case()
    rc, omega_c, _, _, thrust = commanded_attitude(state, rotation, reference, p)
    acceleration = thrust * rotation[:, 2] / vehicle.mass - np.array([0, 0, vehicle.gravity])

    def at(s: float) -> np.ndarray:
        moved, ref = state.copy(), reference.copy()
        moved[0:3] = state[0:3] + s * state[3:6] + 0.5 * s * s * acceleration
        moved[3:6] = state[3:6] + s * acceleration
        ref[0:3] = reference[0:3] + s * reference[3:6] + 0.5 * s * s * reference[6:9]
        ref[3:6] = reference[3:6] + s * reference[6:9]
        ref[18:27] = (reference[18:27].reshape(3, 3) @ expm(hat(s * reference[27:30]))).ravel()
        r = rotation @ expm(hat(s * state[9:12]))
        return np.array(commanded_attitude(moved, r, ref, p)[0]).reshape(3, 3)

    h = 1e-5
    derivative = (at(h) - at(-h)) / (2 * h)
    rc = np.array(rc).reshape(3, 3)
    np.testing.assert_allclose(rc.T @ rc, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(derivative, rc @ hat(np.array(omega_c)), atol=1e-6)


def test_the_moments_give_lee_et_al_attitude_error_dynamics(quadrotor) -> None:
    """With the wrench applied exactly (B⁺ on the four axes, ideal rotors), MuJoCo's angular acceleration Ω̇ gives
    J(Ω̇ + Ω̂RᵀR_cΩ_c) = −k_R e_R − k_Ω e_Ω, i.e. J ė_Ω = −k_R e_R − k_Ω e_Ω − J RᵀR_cΩ̇_c (Ω̇_c neglected), and the
    force is the collective thrust A·Re₃ along body z alone."""
    model, vehicle, controller = quadrotor
    data = mujoco.MjData(model)
    p = controller.parameters()
    for _ in range(10):
        state, rotation, reference = random_case()
        wrench, xi, errors = np.empty(6), np.empty(6), np.empty(12)
        geometric_cascade_kernel(state, rotation, reference, p, wrench, xi, errors)
        rc, omega_c, _, _, thrust = commanded_attitude(state, rotation, reference, p)
        rc, omega_c = np.array(rc).reshape(3, 3), np.array(omega_c)
        assert wrench[0] == 0.0 and wrench[1] == 0.0 and wrench[2] == thrust
        a = (p[KX:KX + 3] * (reference[0:3] - state[0:3]) + p[KV:KV + 3] * (reference[3:6] - state[3:6])
             + vehicle.mass * (reference[6:9] + np.array([0.0, 0.0, vehicle.gravity])))
        assert thrust == pytest.approx(a @ rotation[:, 2], rel=1e-12)  # the collective: A projected on body z
        quaternion = np.empty(4)
        mujoco.mju_mat2Quat(quaternion, rotation.ravel())
        mujoco.mj_resetData(model, data)
        data.qpos[0:3], data.qpos[3:7], data.qvel[3:6] = state[0:3], quaternion, state[9:12]
        data.ctrl[vehicle.actuator_ids] = np.linalg.pinv(vehicle.allocation_matrix) @ wrench
        mujoco.mj_forward(model, data)
        omega, omega_dot = state[9:12], data.qacc[3:6]
        e_r, e_omega = errors[6:9], errors[9:12]
        lhs = vehicle.inertia @ (omega_dot + hat(omega) @ rotation.T @ rc @ omega_c)
        np.testing.assert_allclose(lhs, -p[KR] * e_r - p[KW:KW + 3] * e_omega, atol=1e-9)
        e = 0.5 * (rc.T @ rotation - rotation.T @ rc)
        np.testing.assert_allclose(e_r, [e[2, 1], e[0, 2], e[1, 0]], atol=1e-12)
        np.testing.assert_allclose(e_omega, omega - rotation.T @ rc @ omega_c, atol=1e-12)
        body_force = rotation.T @ (data.qacc[0:3] + np.array([0, 0, vehicle.gravity])) * vehicle.mass
        np.testing.assert_allclose(body_force, [0.0, 0.0, thrust], atol=1e-9)


GAIN = 1.0
SCENARIO = f"""
duration = 6.0
[vehicle]
airframe = "quadrotor_x"
motor_time_constant = 0.0
thrust_limits = false
[initial]
position = [0.4, -0.3, 1.2]
attitude_deg = [10.0, -8.0, 20.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "adaptive"
gain = {GAIN}
[[faults]]
rotors = "all"
effectiveness = [0.7, 0.85, 0.75, 0.9]
start = 0.0
"""
TOLERANCE = 1e-5  # largest allowed increase of V per step, relative to V(0)


def lyapunov_baseline_from_log(simulation, log) -> np.ndarray:
    """Lee et al.'s V₀ from the logged e_x, e_v, e_R, e_Ω and the controller's gains (Ψ = 1 − √(1 − |e_R|²), valid
    below 90° of attitude error): independent of the kernel's own sum."""
    p, mass, inertia = simulation.controller.parameters(), simulation.vehicle.mass, simulation.vehicle.inertia
    e_x, e_v, e_r, e_w = log.position_error, log.velocity_error, log.rotation_error, log.angular_velocity_error
    psi = 1.0 - np.sqrt(1.0 - (e_r ** 2).sum(1))
    return (0.5 * (p[KX:KX + 3] * e_x ** 2).sum(1) + 0.5 * mass * (e_v ** 2).sum(1) + p[C1] * (e_x * e_v).sum(1)
            + 0.5 * np.einsum("ti,ij,tj->t", e_w, inertia, e_w) + p[KR] * psi + p[C2] * (e_r * e_w).sum(1))


@pytest.mark.slow
def test_the_lyapunov_function_never_increases_after_the_fault() -> None:
    simulation, log = fly(scenario_from(SCENARIO))
    assert simulation.controller.name == "geometric_cascade"  # the default for a flat airframe
    np.testing.assert_allclose(log.lyapunov_baseline, lyapunov_baseline_from_log(simulation, log), rtol=1e-9)
    v = log.lyapunov
    assert np.diff(v).max() <= TOLERANCE * v[0]
    assert log.lyapunov_baseline[-1] < 1e-3 * log.lyapunov_baseline[0]
    assert np.abs(log.position_error[-1]).max() < 1e-3


def flipped_signal_kernel(state, rotation, reference, p, wrench_out, adaptation_signal_out, errors_out):
    """The cascade with ξ's sign flipped (a wrong signal the test must catch), in plain Python."""
    v0 = geometric_cascade_kernel(state, rotation, reference, p, wrench_out, adaptation_signal_out, errors_out)
    adaptation_signal_out *= -1.0
    return v0


class FlippedSignal(GeometricCascadeController):
    def kernel(self) -> KernelSpec:
        return KernelSpec(flipped_signal_kernel, self.parameters())


def test_a_wrong_adaptation_signal_is_caught() -> None:
    _, log = fly(scenario_from(SCENARIO).with_controller("geometric_cascade"),
                 FlippedSignal, must_complete=False)
    v = log.lyapunov
    assert np.diff(v).max() > 2 * TOLERANCE * v[0]


REFERENCES = {
    "hover": 'type = "hover"\nposition = [0.5, -0.3, 1.5]\n',
    "step": 'type = "step"\nposition = [0.0, 0.0, 1.0]\ntimes = [2.0, 4.0]\n'
            'positions = [[0.5, 0.0, 1.0], [0.5, 0.5, 1.5]]\n',
    "circle": 'type = "circle"\nradius = 0.5\nperiod = 8.0\naltitude = 1.0\n',
    "lissajous": 'type = "lissajous"\namplitude = [0.5, 0.5, 0.2]\nfrequency = [0.1, 0.2, 0.1]\n',
}


@pytest.mark.slow
@pytest.mark.parametrize("reference", list(REFERENCES))
def test_flat_airframes_default_to_the_cascade_and_fly_every_shipped_reference(reference: str) -> None:
    """Each flat airframe, nominal allocation, 10 s: the final 5 s within 5 cm RMS (hover and steps settled; the
    circle and the Lissajous figure tracked, the reference's jerk neglected in Ω_c)."""
    from hexarotor.engine import BatchFlight

    simulations = []
    for airframe in ("quadrotor_x", "hummingbird_quadrotor", "hexarotor_x", "hexarotor_ppnnpn", "octorotor_x",
                     "coaxial_octorotor"):
        scenario = scenario_from(f'duration = 10.0\n[vehicle]\nairframe = "{airframe}"\n[initial]\n'
                                 f'position = [0.0, 0.0, 1.0]\n[reference]\n{REFERENCES[reference]}'
                                 '[allocation]\ntype = "nominal"\n')
        assert scenario.controller == "geometric_cascade"
        simulations.append(build_simulation(scenario))
    for simulation in simulations:  # one batch per airframe (a batch shares one model)
        result = BatchFlight([simulation]).run()[0]
        name = simulation.model.body(1).name
        assert result.status == "completed", name
        assert result.metrics.final_position_rms_m < 0.05, (reference, name, result.metrics.final_position_rms_m)


def test_fully_actuated_controllers_refuse_a_flat_airframe() -> None:
    for controller in ("backstepping", "geometric", "impedance"):
        scenario = scenario_from('duration = 1.0\n[vehicle]\nairframe = "quadrotor_x"\n[reference]\n'
                                 f'type = "hover"\n[controller]\ntype = "{controller}"\n')
        with pytest.raises(ScenarioError, match=f"controller.type: '{controller}' needs a fully actuated vehicle"):
            build_simulation(scenario)


def test_gains_are_derived_from_the_vehicle_and_the_cross_terms_kept_inside_lee_et_al_bounds(quadrotor) -> None:
    _, vehicle, controller = quadrotor
    p = controller.parameters()
    assert p[KX:KX + 3] == pytest.approx([9.0 * vehicle.mass] * 3)
    assert p[KV:KV + 3] == pytest.approx([6.0 * vehicle.mass] * 3)
    assert p[KR] == pytest.approx(225.0 * min(np.diag(vehicle.inertia)))
    assert p[KW:KW + 3] == pytest.approx(1.7 * np.sqrt(p[KR] * np.diag(vehicle.inertia)))
    assert 0 < p[C1] < math.sqrt(p[KX] * vehicle.mass) and 0 < p[C2] < math.sqrt(p[KR] * min(np.diag(vehicle.inertia)))
    with pytest.raises(ValueError, match="c1 must be in"):
        from hexarotor.controllers.geometric_cascade import CascadeGains
        GeometricCascadeController(vehicle.mass, vehicle.inertia, CascadeGains(c1=1e3))
