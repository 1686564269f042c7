"""The dm_env task: dm_env's own conformance tests, a scripted policy (backstepping + the adaptive law) that must
reproduce `hexarotor run` to 1e-9, a random policy, hand-checked observations and rewards, and the episode sampler."""

import math
import unittest
from pathlib import Path

import numpy as np
import pytest
from conftest import KeepLog
from dm_env import test_utils

from hexarotor.controllers.kinematics import rotation_from_euler
from hexarotor.envs import task as hexarotor_env
from hexarotor.physics.state import quaternion_from_euler
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario
from hexarotor.scenario.schema import ScenarioError


class ThrustEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return hexarotor_env.load("circle_fault", seed=1, duration=0.03, faults="allocators")


class CorrectionEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return hexarotor_env.load("circle_wind", action="correction", seed=2, duration=0.03, position_spread=0.2)


class OctorotorEnvironmentTest(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """The same conformance on eight rotors, with faults drawn over all eight at every episode."""

    def make_object_under_test(self):
        return hexarotor_env.load("circle", seed=3, duration=0.03, faults="allocators", vehicle="tilted_octorotor")


def test_the_octorotors_action_and_observation_are_eight_wide() -> None:
    from hexarotor import envs

    env = envs.load("hover", seed=0, duration=0.02, vehicle="reversible_octorotor")
    assert env.action_spec().shape == (8,) and env.observation_spec()["rotor_thrusts"].shape == (8,)
    np.testing.assert_array_equal(env.action_spec().minimum, [-8.0] * 8)  # reversible: the range goes below zero
    env.reset()
    step = env.step(np.full(8, 3.5))
    assert step.observation["rotor_thrusts"].shape == (8,)
    with pytest.raises(ValueError, match="action: must be 8 finite numbers"):
        env.step(np.zeros(6))


def engine_log(scenario):
    keep = KeepLog()
    assert build_simulation(scenario).run([keep]).status == "completed"
    return keep.log


@pytest.fixture(scope="module")
def circle_fault_run():
    return engine_log(load_scenario("circle_fault"))


def test_a_scripted_policy_reproduces_hexarotor_run(circle_fault_run) -> None:
    """Backstepping and the adaptive law, run by the policy from the observations, through the thrust action:
    the flight of `hexarotor run circle_fault` (30 s, a fault at 12 s, motor lag, limits) to 1e-9."""
    environment = hexarotor_env.load("circle_fault", seed=0)
    policy = build_simulation(load_scenario("circle_fault"))
    controller, allocator = policy.controller.kernel(), policy.allocator.kernel()
    theta = allocator.state.copy()
    rotation, wrench, xi, errors = np.empty((3, 3)), np.empty(6), np.empty(6), np.empty(12)
    thrust, estimate = np.empty(6), np.empty(6)
    timestep = environment.reset()
    positions = [timestep.observation["position"]]
    while not timestep.last():
        o = timestep.observation
        measured = np.concatenate([o["position"], o["velocity"], o["attitude"], o["body_rates"]])
        rotation_from_euler(measured[6:9], rotation)
        controller.function(measured, rotation, o["reference"], controller.parameters, wrench, xi, errors)
        allocator.function(wrench, xi, policy.control_period, allocator.parameters, theta, np.ones(6), measured,
                           thrust, estimate)
        timestep = environment.step(thrust)
        positions.append(timestep.observation["position"])
    flown = np.array(positions)
    logged = circle_fault_run.position
    assert flown.shape[0] == logged.shape[0] + 1  # the env also shows the state after the last step
    np.testing.assert_allclose(flown[:-1], logged, rtol=0.0, atol=1e-9)
    assert np.abs(logged[-1] - logged[12000]).max() > 0.1  # it flew the circle, through the fault


def test_the_correction_action_with_zeros_is_the_scenario_s_own_flight(circle_fault_run) -> None:
    environment = hexarotor_env.load("circle_fault", action="correction", seed=0)
    timestep, positions = environment.reset(), []
    while not timestep.last():
        positions.append(timestep.observation["position"])
        timestep = environment.step(np.zeros(6))
    np.testing.assert_allclose(np.array(positions), circle_fault_run.position, rtol=0.0, atol=1e-9)


def test_a_random_policy_runs_a_thousand_steps() -> None:
    environment = hexarotor_env.load("circle_fault", seed=3, duration=0.4, faults="allocators",
                                     position_spread=0.5, attitude_spread_deg=20.0)
    spec = environment.action_spec()
    rng = np.random.default_rng(0)
    timestep, episodes = environment.reset(), 1
    for _ in range(1000):
        timestep = environment.step(rng.uniform(spec.minimum, spec.maximum))
        assert np.isfinite(timestep.reward) and 0.0 < timestep.reward <= 1.0
        if timestep.last():
            timestep, episodes = environment.reset(), episodes + 1
    assert episodes >= 2


def test_observation_and_reward_at_a_known_state() -> None:
    """`hover`'s set point is (1, 1, 2): placed 0.1 m off it and rolled by 0.2 rad, each factor of the reward is
    1/2."""
    environment = hexarotor_env.load("hover", seed=0, duration=1.0)
    environment.reset()
    physics, task = environment.physics, environment.task
    with physics.reset_context():
        physics.data.qpos[0:3] = (1.1, 1.0, 2.0)
        physics.data.qpos[3:7] = quaternion_from_euler(np.array([0.2, 0.0, 0.0]))
        physics.data.qvel[:] = (0.5, 0.0, 0.0, 0.0, 0.0, 0.3)
    task._sense(physics)
    observation = task.get_observation(physics)
    np.testing.assert_allclose(observation["position"], (1.1, 1.0, 2.0), atol=1e-15)
    np.testing.assert_allclose(observation["velocity"], (0.5, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(observation["attitude"], (0.2, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(observation["body_rates"], (0.0, 0.0, 0.3), atol=1e-15)
    np.testing.assert_allclose(observation["quaternion"], (math.cos(0.1), math.sin(0.1), 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(observation["reference"][0:3], (1.0, 1.0, 2.0), atol=1e-15)
    np.testing.assert_allclose(observation["reference"][18:27], np.eye(3).ravel(), atol=1e-15)
    assert task.attitude_error(physics) == pytest.approx(0.2, abs=1e-12)
    assert task.get_reward(physics) == pytest.approx(0.25, abs=1e-12)
    physics.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    assert task.get_reward(physics) == pytest.approx(0.5, abs=1e-12)
    assert task.get_termination(physics) is None
    physics.data.qpos[0:3] = (61.0, 1.0, 2.0)  # beyond the 50 m divergence limit
    assert task.get_termination(physics) == 0.0
    np.testing.assert_array_equal(physics.effectiveness(), 1.0)


def test_episodes_sample_faults_reproducibly_from_the_seed() -> None:
    def faults_seen(seed: int) -> list[tuple]:
        environment = hexarotor_env.load("circle_fault", seed=seed, duration=0.01, faults="allocators")
        seen = []
        for _ in range(4):
            environment.reset()
            schedule = environment.task.faults
            seen.append(tuple(np.round(schedule.kernel().parameters, 12)))
        return seen

    first = faults_seen(7)
    assert first == faults_seen(7)
    assert len(set(first)) == 4  # a new fault each episode
    assert first != faults_seen(8)


@pytest.mark.parametrize(("arguments", "key"), [
    ({"action": "torque"}, "action"),
    ({"position_spread": -1.0}, "position_spread"),
    ({"attitude_spread_deg": float("nan")}, "attitude_spread_deg"),
    ({"faults": 3}, "faults"),
    ({"allocation": "magic"}, "allocation"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"position_spread": "a"}, "position_spread"),
    ({"duration": "5"}, "duration"),
    ({"foo": 1}, "foo"),
])
def test_bad_arguments_are_one_line_errors(arguments: dict, key: str) -> None:
    with pytest.raises(ScenarioError, match=key):
        hexarotor_env.load("hover", **arguments)


def test_a_scenario_that_is_not_a_name_is_a_clear_error() -> None:
    with pytest.raises(ScenarioError, match="scenario"):
        hexarotor_env.load(3)


@pytest.mark.parametrize("action", [np.full(5, 4.0), np.full(7, 4.0), np.full((6, 1), 4.0), [4.0] * 5 + [np.nan],
                                    [4.0] * 5 + [np.inf], "thrust", None])
def test_an_action_must_be_six_finite_numbers(action) -> None:
    environment = hexarotor_env.load("hover", seed=0, duration=0.05)
    environment.reset()
    with pytest.raises(ValueError, match="action: must be 6 finite numbers"):
        environment.step(action)


def test_gymnasium_through_shimmy() -> None:
    """The README's example: the environment as a Gymnasium one, through shimmy's dm_control wrapper."""
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    environment = DmControlCompatibilityV0(hexarotor_env.load("hover", seed=0, duration=0.05))
    observation, _ = environment.reset(seed=0)
    assert set(observation) == {"position", "velocity", "attitude", "body_rates", "quaternion", "rotor_thrusts",
                                "reference"}
    hover = np.full(6, 4.7947)
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated):
        observation, reward, terminated, truncated, _ = environment.step(hover)
        steps += 1
    assert steps == 50 and truncated and not terminated
    assert 0.0 < reward <= 1.0
    assert environment.action_space.shape == (6,)


@pytest.mark.slow
def test_the_environment_flies_rotor_physics_as_hexarotor_run_does(tmp_path) -> None:
    """The x500 with its rotor-speed motors, rotor drag, rolling moment and rotor inertia, a motor failure and a
    delayed rotor at 250 Hz control (four physics steps each): the correction action with zeros is the engine's
    own flight (the env runs the rotor stage before every physics step, as the engine does)."""
    text = (Path(__file__).parent.parent / "scenarios" / "x500_hover.toml").read_text()
    # (4 m up: the motor failure's fall of 3.9 m in its last second ends above the floor)
    text = text.replace("duration = 10.0", "duration = 3.0\n[simulation]\ncontrol_rate = 250.0\n[initial]\n"
                        "position = [0.0, 0.0, 4.0]").replace("[1.0, 0.0, 1.5]", "[1.0, 0.0, 5.5]") + (
        '\n[[faults]]\ntype = "delayed"\nrotors = [2]\nsteps = 3\nstart = 1.0\n'
        '[[faults]]\ntype = "motor_off"\nrotors = [3]\nstart = 2.0\n')
    path = tmp_path / "x500.toml"
    path.write_text(text)
    logged = engine_log(load_scenario(str(path)))
    environment = hexarotor_env.load(str(path), action="correction", seed=0)
    timestep, positions, speeds = environment.reset(), [], []
    while not timestep.last():
        positions.append(timestep.observation["position"])
        timestep = environment.step(np.zeros(4))
        speeds.append(environment.task.rotor_speed.copy())
    np.testing.assert_allclose(np.array(positions), logged.position, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(np.array(speeds), logged.rotor_speed, rtol=1e-12)
    assert np.abs(logged.position[-1] - logged.position[500]).max() > 0.1  # the motor failure shows


def test_an_episode_ends_where_the_engine_crashes(tmp_path) -> None:
    """No thrust from 1.5 m: the vehicle falls and crashes on the floor. The episode (thrust action, zeros) ends at
    the control step where the engine's open-loop flight of zero thrust ends `crashed`, having observed the heights
    the engine logged."""
    path = tmp_path / "drop.toml"
    path.write_text('duration = 2.0\n[vehicle]\nmotor_time_constant = 0.0\n[initial]\nposition = [0.0, 0.0, 1.5]\n'
                    '[reference]\ntype = "hover"\nposition = [0.0, 0.0, 1.5]\n[controller]\ntype = "open_loop"\n'
                    "times = [0.0]\nthrusts = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]\n")
    keep = KeepLog()
    result = build_simulation(load_scenario(str(path))).run([keep])
    assert result.status == "crashed" and result.crash["reason"] == "impact_speed"
    environment = hexarotor_env.load(str(path), action="thrust", seed=0)
    timestep, heights = environment.reset(), []
    while not timestep.last():
        heights.append(timestep.observation["position"][2])
        timestep = environment.step(np.zeros(6))
    assert environment.task.crashed and len(heights) == result.steps
    np.testing.assert_allclose(heights, keep.log.position[:, 2], rtol=0.0, atol=1e-12)


def test_the_environment_flies_the_onboard_suite_and_its_filter_as_hexarotor_run_does(tmp_path) -> None:
    """The x500 on its IMU, motion capture and ESC telemetry (noise off: the draws of the environment and of the
    engine differ), through the error-state Kalman filter: the correction action with zeros is the engine's own
    flight, the observation is the filter's estimate, and the task holds the ESC telemetry's rotor-speed feedback."""
    text = (Path(__file__).parent.parent / "scenarios" / "x500_hover_onboard.toml").read_text()
    text = text.replace("duration = 10.0", "duration = 1.0").replace(
        "latency = 0.005", "latency = 0.005\nposition_noise_std = 0.0\nattitude_noise_std_deg = 0.0").replace(
        'part = "icm42688p"', 'part = "ideal"') + "[sensors.esc]\nupdate_rate = 200.0\nnoise_std = 0.0\n"
    path = tmp_path / "onboard.toml"
    path.write_text(text)
    logged = engine_log(load_scenario(str(path)))
    environment = hexarotor_env.load(str(path), action="correction", seed=0)
    timestep, observed, true, feedback = environment.reset(), [], [], []
    while not timestep.last():
        observed.append(timestep.observation["position"])
        true.append(environment.task.true_state[0:3].copy())
        feedback.append(environment.task.rotor_speeds.copy())
        timestep = environment.step(np.zeros(4))
    estimate = np.column_stack([logged.column(f"estimate_{a}")[:, 0] for a in "xyz"])
    np.testing.assert_allclose(np.array(true), logged.position, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(np.array(observed), estimate, rtol=0.0, atol=1e-9)
    assert np.abs(logged.position[-1] - logged.position[0]).max() > 0.1  # it flies towards its set point
    readings = logged.column("rotor_speed_measured_1")[:, 0]
    released = np.flatnonzero(np.isfinite(readings))
    np.testing.assert_allclose(np.array(feedback)[released, 0], readings[released], rtol=1e-12)
    assert np.all(np.array(feedback)[released[0]:, 4] == 1.0)  # FEEDBACK_ESC
