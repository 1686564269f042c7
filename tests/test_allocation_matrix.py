"""B read from the compiled model against the wrench MuJoCo applies, the formula of docs/equations.md, and hover."""

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from conftest import IDEAL

from hexarotor.physics.state import quaternion_from_euler
from hexarotor.vehicle import GRAVITY, allocation_matrix_formula, read_vehicle
from hexarotor.vehicle.model import MODELS_DIR, VehicleOverrides, build_model

VARIANTS = [
    VehicleOverrides(),
    VehicleOverrides(tilt_deg=30.0, arm_length=0.32, drag_coefficient=0.02),
    VehicleOverrides(tilt_deg=60.0, mass=3.1, inertia=(0.03, 0.035, 0.06)),
]


def applied_wrench(model: mujoco.MjModel, actuator: int, attitude: np.ndarray) -> np.ndarray:
    """Body-frame force and moment MuJoCo applies for a unit command on one actuator (ideal actuator)."""
    data = mujoco.MjData(model)
    data.qpos[3:7] = quaternion_from_euler(attitude)
    data.ctrl[actuator] = 1.0
    mujoco.mj_forward(model, data)
    rotation = data.xmat[1].reshape(3, 3)
    # Free joint: qfrc[0:3] is the world-frame force, qfrc[3:6] the body-frame torque about the body origin,
    # which is the centre of mass in this model (checked below).
    assert np.allclose(model.body_ipos[1], 0.0)
    return np.concatenate([rotation.T @ data.qfrc_actuator[0:3], data.qfrc_actuator[3:6]])


@pytest.mark.parametrize("overrides", VARIANTS)
def test_b_equals_the_wrench_mujoco_applies(overrides: VehicleOverrides) -> None:
    model = build_model(replace(overrides, motor_time_constant=0.0, thrust_limits=False))
    matrix = read_vehicle(model).allocation_matrix
    attitude = np.array([0.3, -0.4, 1.1])
    for i in range(6):
        np.testing.assert_allclose(applied_wrench(model, i, attitude), matrix[:, i], atol=1e-9, rtol=0)


@pytest.mark.parametrize("overrides", VARIANTS)
def test_b_equals_the_formula(overrides: VehicleOverrides) -> None:
    vehicle = read_vehicle(build_model(overrides))
    formula = allocation_matrix_formula(
        overrides.arm_length or 0.25, math.radians(overrides.tilt_deg or 47.0), overrides.drag_coefficient or 0.016
    )
    np.testing.assert_allclose(vehicle.allocation_matrix, formula, atol=1e-9, rtol=0)


def test_b_has_full_rank_and_the_documented_conditioning() -> None:
    matrix = read_vehicle(build_model()).allocation_matrix
    assert np.linalg.matrix_rank(matrix) == 6
    # docs/equations.md: at 47 deg the length-normalised B is best conditioned, cond ≈ 1.33.
    normalised = np.diag([1, 1, 1, 1 / 0.25, 1 / 0.25, 1 / 0.25]) @ matrix
    assert np.linalg.cond(normalised) == pytest.approx(1.33, abs=0.01)
    vehicle = read_vehicle(build_model())
    assert vehicle.arm_length() == pytest.approx(0.25, abs=1e-12)
    assert vehicle.normalised_condition_number() == pytest.approx(np.linalg.cond(normalised), rel=1e-12)


def test_rotor_frames_match_the_documented_geometry() -> None:
    vehicle = read_vehicle(build_model())
    for i in range(6):
        psi, spin = i * math.pi / 3, 1 if i % 2 == 0 else -1
        np.testing.assert_allclose(vehicle.rotor_positions[i], [0.25 * math.cos(psi), 0.25 * math.sin(psi), 0],
                                   atol=1e-15)
        tangent = np.array([-math.sin(psi), math.cos(psi), 0.0])
        alpha = math.radians(47)
        np.testing.assert_allclose(vehicle.rotor_axes[i], math.cos(alpha) * np.array([0, 0, 1.0])
                                   + spin * math.sin(alpha) * tangent, atol=1e-12)


def test_hover_thrust_is_mg_over_6_cos_alpha_and_holds_the_vehicle() -> None:
    model = build_model(IDEAL)
    vehicle = read_vehicle(model)
    expected = vehicle.mass * GRAVITY / (6 * math.cos(math.radians(47.0)))
    np.testing.assert_allclose(vehicle.hover_thrust(), expected, rtol=1e-12)
    assert expected == pytest.approx(4.795, abs=5e-4)
    data = mujoco.MjData(model)
    data.ctrl[:] = vehicle.hover_thrust()
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qacc, 0.0, atol=1e-9)


def test_hover_keyframe_matches_the_model() -> None:
    model = build_model()
    vehicle = read_vehicle(model)
    np.testing.assert_allclose(model.key("hover").ctrl, vehicle.hover_thrust(), atol=1e-5)
    assert model.key("hover").act.size == 0  # the motors' states live in the rotor stage, not in MuJoCo


def test_controller_facts_are_read_from_the_model() -> None:
    vehicle = read_vehicle(build_model(VehicleOverrides(mass=3.5, inertia=(0.1, 0.2, 0.3), max_thrust=12.0)))
    assert vehicle.mass == 3.5
    np.testing.assert_allclose(vehicle.inertia, np.diag([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(vehicle.thrust_max, 12.0)
    hover = 3.5 * GRAVITY / (6 * math.cos(math.radians(47.0)))  # m g / (6 cos α) per rotor
    np.testing.assert_allclose(vehicle.effectiveness_floor(), hover / 12.0, rtol=1e-12)


def test_vehicle_composes_into_an_arena_with_dm_control() -> None:
    from dm_control import mjcf

    arena = mjcf.RootElement(model="arena")
    arena.worldbody.add("geom", type="plane", size=[5, 5, 0.1])
    vehicle = mjcf.from_path(str(MODELS_DIR / "hexarotor.xml"))
    # As with Menagerie vehicles, the free joint moves to the attachment frame.
    vehicle.find("joint", "root").remove()
    arena.attach(vehicle).add("freejoint")
    for actuator in vehicle.find_all("actuator"):
        actuator.dyntype, actuator.actearly = "none", False  # ideal motors: force = gain · ctrl
    vehicle.find("key", "hover").act = None  # no motor states without motor dynamics
    physics = mjcf.Physics.from_mjcf_model(arena)
    assert physics.model.nu == 6
    names = [physics.model.actuator(i).name for i in range(6)]
    assert names == [f"thesis_hexarotor/thrust_{i}" for i in range(1, 7)]
    # The composed vehicle applies the same wrench per newton as the testbed's own model, to the six digits
    # MuJoCo's XML writer keeps (the testbed itself flies the rotor table, not this file).
    own = read_vehicle(build_model(IDEAL)).allocation_matrix
    for i in range(6):
        physics.data.ctrl[:] = 0.0
        physics.data.ctrl[i] = 1.0
        mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
        np.testing.assert_allclose(physics.data.qfrc_actuator[:6], own[:, i], atol=2e-6)


def test_gravity_is_read_from_the_model() -> None:
    # On Mars the hover thrust is m g / (6 cos α) with g = 3.71, and it holds the vehicle still there.
    model = build_model(IDEAL)
    model.opt.gravity[:] = (0.0, 0.0, -3.71)
    vehicle = read_vehicle(model)
    assert vehicle.gravity == 3.71 and vehicle.rotor_count == 6
    np.testing.assert_allclose(vehicle.hover_thrust(), 2.0 * 3.71 / (6 * math.cos(math.radians(47.0))), rtol=1e-12)
    data = mujoco.MjData(model)
    data.ctrl[:] = vehicle.hover_thrust()
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qacc, 0.0, atol=1e-9)
    model.opt.gravity[:] = (1.0, 0.0, -9.81)
    with pytest.raises(ValueError, match="gravity must point along −z"):
        read_vehicle(model)
