"""The geometric (SE(3)) controller: its kinematic identities by finite differences, every term of its law through
the error dynamics it is designed to produce (MuJoCo's accelerations as the truth, at any attitude, upside down
included), and its Lyapunov function along an adaptive flight, which a wrong adaptation signal must break:

    ė_R = ½(tr(E) I − E) e_Ω,  Ψ̇ = e_R · e_Ω                    (E = RᵀR_d, e_Ω = Ω − E Ω_d)
    m ė₁ = −e_x − K₂ e₁,  J ė₂ = e_R − K₄ e₂                     (ė₂ = u̇₂ − Ω̇, u₂ = E Ω_d − K₃ e_R)
"""


import mujoco
import numpy as np
import pytest
from conftest import fly, scenario_from
from numba import njit
from test_lyapunov import FlippedAdaptive

from hexarotor.control.attitude_references import rotation_from_euler_angles, rotation_from_quaternion
from hexarotor.controllers.backstepping import BacksteppingGains
from hexarotor.controllers.geometric import GeometricController, geometric_kernel
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import VehicleOverrides, build_model

GAINS = BacksteppingGains(k1=(1.5, 2.0, 2.5), k2=(7.0, 8.0, 9.0), k3=(5.0, 6.0, 7.0), k4=(0.5, 0.6, 0.7))
K1, K2, K3, K4 = (np.asarray(k) for k in (GAINS.k1, GAINS.k2, GAINS.k3, GAINS.k4))
RNG = np.random.default_rng(5)


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def expm_so3(w: np.ndarray) -> np.ndarray:
    """exp([w]×) by Rodrigues (typed here from its definition)."""
    angle = np.linalg.norm(w)
    if angle < 1e-15:
        return np.eye(3) + hat(w)
    k = hat(w / angle)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def rotation_error(r: np.ndarray, rd: np.ndarray) -> tuple[np.ndarray, float]:
    """e_R = ½(R_dᵀR − RᵀR_d)^∨ and Ψ = ½ tr(I − R_dᵀR), typed from the definitions."""
    s = 0.5 * (rd.T @ r - r.T @ rd)
    return np.array([s[2, 1], s[0, 2], s[1, 0]]), 0.5 * np.trace(np.eye(3) - rd.T @ r)


def random_rotation() -> np.ndarray:
    return rotation_from_quaternion(tuple(RNG.normal(size=4)))


def random_case() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """qpos (7), qvel (6), reference (33): any attitude, |Ω| up to ≈ 15 rad/s, a random rotation reference."""
    quaternion = RNG.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    qpos = np.concatenate([RNG.normal(0.0, 1.0, 3), quaternion])
    qvel = np.concatenate([RNG.normal(0.0, 2.0, 3), RNG.normal(0.0, 6.0, 3)])
    reference = np.zeros(33)
    reference[0:9] = RNG.normal(0.0, 1.0, 9)  # X_d, Ẋ_d, Ẍ_d
    reference[18:27] = random_rotation().ravel()
    reference[27:33] = RNG.normal(0.0, 2.0, 6)  # Ω_d, Ω̇_d
    return qpos, qvel, reference


CASES = [random_case() for _ in range(40)]


@pytest.fixture(scope="module")
def plant():
    model = build_model(VehicleOverrides(motor_time_constant=0.0, thrust_limits=False))
    vehicle = read_vehicle(model)
    return model, mujoco.MjData(model), vehicle, GeometricController(vehicle.mass, vehicle.inertia, GAINS)


def closed_loop_at(plant, qpos, qvel, reference):
    """Apply B⁻¹ W_des for this state (R from MuJoCo's quaternion, not from Euler angles); return R, errors, ξ,
    V₀ and MuJoCo's accelerations."""
    model, data, vehicle, controller = plant
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = qpos, qvel
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, qpos[3:7])
    rotation = rotation.reshape(3, 3)
    state = np.concatenate([qpos[0:3], qvel[0:3], np.full(3, np.nan), qvel[3:6]])  # no Euler angles: NaN
    wrench, xi, errors = np.empty(6), np.empty(6), np.empty(12)
    v0 = controller.compute(state, rotation, reference, wrench, xi, errors)
    data.ctrl[vehicle.actuator_ids] = np.linalg.solve(vehicle.allocation_matrix, wrench)
    mujoco.mj_forward(model, data)
    return rotation, errors, xi, v0, data.qacc.copy()


def reference_motion(reference: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """R_d and Ω_d a time s later, to second order: Ṙ_d = R_d[Ω_d]×, Ω̇_d constant."""
    rd, od, od_dot = reference[18:27].reshape(3, 3), reference[27:30], reference[30:33]
    return rd @ expm_so3(s * od + 0.5 * s * s * od_dot), od + s * od_dot


@pytest.mark.parametrize("case", range(10))
def test_rotation_error_rate_and_psi_rate_by_finite_differences(case: int) -> None:
    qpos, qvel, reference = CASES[case]
    r = rotation_from_quaternion(tuple(qpos[3:7]))
    omega, h = qvel[3:6], 1e-6
    e = r.T @ reference[18:27].reshape(3, 3)
    e_omega = omega - e @ reference[27:30]

    def at(s: float) -> tuple[np.ndarray, float]:
        return rotation_error(r @ expm_so3(s * omega), reference_motion(reference, s)[0])

    (e_r_plus, psi_plus), (e_r_minus, psi_minus) = at(h), at(-h)
    c = 0.5 * (np.trace(e) * np.eye(3) - e)
    np.testing.assert_allclose((e_r_plus - e_r_minus) / (2 * h), c @ e_omega, atol=1e-8)
    e_r, _ = rotation_error(r, reference[18:27].reshape(3, 3))
    assert abs((psi_plus - psi_minus) / (2 * h) - e_r @ e_omega) < 1e-8


@pytest.mark.parametrize("case", range(len(CASES)))
def test_geometric_error_dynamics(plant, case: int) -> None:
    qpos, qvel, reference = CASES[case]
    rotation, errors, xi, v0, qacc = closed_loop_at(plant, qpos, qvel, reference)
    vehicle = plant[2]
    mass, inertia = vehicle.mass, vehicle.inertia
    e_x, e_1, e_r, e_2 = errors[0:3], errors[3:6], errors[6:9], errors[9:12]
    rd, omega = reference[18:27].reshape(3, 3), qvel[3:6]
    expected_e_r, psi = rotation_error(rotation, rd)
    np.testing.assert_allclose(e_r, expected_e_r, atol=1e-12)

    def u2(s: float) -> np.ndarray:
        rd_s, od_s = reference_motion(reference, s)
        r_s = rotation @ expm_so3(s * omega)
        return r_s.T @ rd_s @ od_s - K3 * rotation_error(r_s, rd_s)[0]

    h = 1e-6
    np.testing.assert_allclose(e_2, u2(0.0) - omega, atol=1e-12)
    u2_dot = (u2(h) - u2(-h)) / (2 * h)
    np.testing.assert_allclose(inertia @ (u2_dot - qacc[3:6]), e_r - K4 * e_2, atol=1e-7)
    u1_dot = reference[6:9] + K1 * (reference[3:6] - qvel[0:3])
    np.testing.assert_allclose(mass * (u1_dot - qacc[0:3]), -e_x - K2 * e_1, atol=1e-9)
    np.testing.assert_allclose(xi, np.concatenate([rotation.T @ e_1, e_2]), atol=1e-12)
    expected_v0 = 0.5 * e_x @ e_x + 0.5 * mass * e_1 @ e_1 + psi + 0.5 * e_2 @ inertia @ e_2
    assert v0 == pytest.approx(expected_v0, rel=1e-12)
    assert np.linalg.norm(np.cross(omega, inertia @ omega)) > 1e-2  # the gyroscopic term matters here


def test_near_the_reference_it_is_backstepping_to_first_order() -> None:
    """Level, at a small attitude error, the two laws ask for the same wrench to first order."""
    from hexarotor.controllers.backstepping import BacksteppingController

    vehicle = read_vehicle(build_model())
    geometric = GeometricController(vehicle.mass, vehicle.inertia)
    backstepping = BacksteppingController(vehicle.mass, vehicle.inertia)
    eta_d = np.array([0.0, 0.0, 0.3])  # level: W(η) = I, so e_R ≈ −e_η (elsewhere e_R ≈ −W(η) e_η)
    eta = eta_d + 1e-3 * RNG.normal(size=3)
    state = np.concatenate([[0.1, 0.0, 1.0], [0.0, 0.2, 0.0], eta, 1e-3 * RNG.normal(size=3)])
    reference = np.zeros(33)
    reference[2], reference[9:12] = 1.0, eta_d
    reference[18:27] = rotation_from_euler_angles(eta_d).ravel()
    wrench = {"geometric": np.empty(6), "backstepping": np.empty(6), "on the reference": np.empty(6)}
    xi, errors = np.empty(6), np.empty(12)
    geometric.compute(state, rotation_from_euler_angles(eta), reference, wrench["geometric"], xi, errors)
    backstepping.compute(state, rotation_from_euler_angles(eta), reference, wrench["backstepping"], xi, errors)
    on_reference = np.concatenate([state[:6], eta_d, np.zeros(3)])
    backstepping.compute(on_reference, rotation_from_euler_angles(eta_d), reference, wrench["on the reference"],
                         xi, errors)
    np.testing.assert_allclose(wrench["geometric"], wrench["backstepping"], atol=2e-5)  # second order: ~1e-6
    assert np.abs(wrench["backstepping"][3:] - wrench["on the reference"][3:]).max() > 5e-4  # first order


# ---- The Lyapunov function along a flight -------------------------------------------------------------------

GAIN = 1.0
# Ideal actuators (the proof's assumptions), upside down at the start (pitch 150°: no Euler form can follow),
# weak attitude gains; a constant fault on every rotor from t = 0.
SCENARIO = f"""
duration = 6.0
[vehicle]
motor_time_constant = 0.0
thrust_limits = false
[initial]
position = [0.0, 0.0, 1.0]
attitude_deg = [20.0, 150.0, 0.0]
[reference]
type = "circle"
radius = 1.0
period = 10.0
altitude = 1.0
[controller]
type = "geometric"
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
TOLERANCE = 1e-5  # largest allowed increase of V per step, relative to V(0) (as for backstepping)


def lyapunov_from_log(simulation, log) -> np.ndarray:
    """V = V₀ + (1/2δ) tr(Θ̃ᵀΛΘ̃) from the logged state, references, Θ̂ and true Λ, with Ψ from the logged
    attitude and R_d (independent of the controller's own errors and V)."""
    mass, inertia = simulation.vehicle.mass, simulation.vehicle.inertia
    rotations = np.array([rotation_from_euler_angles(eta) for eta in log.attitude])
    rd = log.reference_rotation.reshape(-1, 3, 3)
    psi = 0.5 * (3.0 - np.einsum("tij,tij->t", rd, rotations))
    e2 = log.angular_velocity_error
    v0 = (0.5 * ((log.reference_position - log.position) ** 2).sum(1) + 0.5 * mass * (log.velocity_error**2).sum(1)
          + psi + 0.5 * np.einsum("ti,ij,tj->t", e2, inertia, e2))
    b_inverse = np.linalg.inv(simulation.vehicle.allocation_matrix)
    theta = log.allocator_state.reshape(-1, 6, 6)
    ideal = (1.0 / log.effectiveness - 1.0)[:, :, None] * b_inverse[None]
    error = theta - ideal
    return v0 + np.einsum("ti,tij,tij->t", log.effectiveness, error, error) / (2 * GAIN)


@njit(cache=True)
def world_frame_signal_kernel(state, rotation, reference, p, wrench_out, xi_out, errors_out):
    """The geometric law with a classic mistake in ξ: the force part e₁ left in the world frame (Rᵀ dropped)."""
    v0 = geometric_kernel(state, rotation, reference, p, wrench_out, xi_out, errors_out)
    for i in range(3):
        xi_out[i] = errors_out[3 + i]
    return v0


class WorldFrameSignal(GeometricController):
    def kernel(self) -> KernelSpec:
        return KernelSpec(world_frame_signal_kernel, self.parameters())


def worst_increase(simulation, log) -> float:
    v = lyapunov_from_log(simulation, log)
    return float(np.diff(v).max() / v[0])


def test_geometric_lyapunov_function_never_increases_after_the_fault() -> None:
    simulation, log = fly(scenario_from(SCENARIO))
    v = lyapunov_from_log(simulation, log)
    np.testing.assert_allclose(log.lyapunov, v, rtol=1e-9)  # the run's own V agrees with this computation
    assert np.diff(v).max() <= TOLERANCE * v[0]
    assert v[-1] < 0.7 * v[0]  # measured 0.54: Θ̃ need not vanish (no persistent excitation)
    assert log.lyapunov_baseline[-1] < 0.05 * log.lyapunov_baseline[0]
    assert np.degrees(np.abs(log.attitude[0, [0, 2]])).min() > 90.0  # it did start upside down (φ, ψ re-expressed)


@pytest.mark.slow
def test_a_wrong_adaptation_signal_is_caught() -> None:
    simulation, log = fly(scenario_from(SCENARIO), WorldFrameSignal, must_complete=False)
    assert worst_increase(simulation, log) > 2 * TOLERANCE


def test_a_flipped_update_law_is_caught_with_the_geometric_controller() -> None:
    simulation, log = fly(scenario_from(SCENARIO), allocator_class=FlippedAdaptive, gain=GAIN, must_complete=False)
    assert worst_increase(simulation, log) > 2 * TOLERANCE
