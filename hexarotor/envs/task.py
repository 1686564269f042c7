"""A dm_env task for learning fault-tolerant control, in the style of the dm_control suite: a `Physics` subclass
with named accessors, a `Task` that samples the initial state and a fault at every episode, and `load` that builds
the `dm_control.rl.control.Environment` from a scenario file (docs/env.md).

    env = hexarotor.envs.task.load("circle_fault", action="correction", seed=0, faults="allocators")
    timestep = env.reset()
    timestep = env.step(np.zeros(6))

The flight is the testbed's: the scenario's model, control rate, references, sensor model, disturbance and fault
schedule, the thrust range and the motor lag, stepped by `mj_step` exactly as `hexarotor run` steps it, on the floor
of hexarotor.physics.ground (contact detection on near the floor, as the engine does it; a crash on the floor ends
the episode, as a divergence does; a landing disarms the motors as the scenario says).
"""

import math
import os
from collections import OrderedDict
from dataclasses import dataclass, fields, replace
from typing import Any

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")  # headless unless the user chose a renderer: no GLFW warning
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from hexarotor.campaign.file import FaultDistribution
from hexarotor.campaign.load import load_campaign
from hexarotor.campaign.runs import sample_fault
from hexarotor.controllers.kernel import ALLOCATION_ARGUMENTS, CONTROLLER_ARGUMENTS
from hexarotor.controllers.kinematics import rotation_from_euler
from hexarotor.controllers.state_layout import REFERENCE_SIZE, STATE_SIZE
from hexarotor.engine.flight import rotor_row, vehicle_ground_row
from hexarotor.engine.layout import DISTURBANCE_SIZE, MEASURED_SIZE
from hexarotor.faults.schedule import FaultSchedule
from hexarotor.io.toml_text import dumps
from hexarotor.physics.actuation import apply_thrust
from hexarotor.physics.disturbances import NoDisturbance
from hexarotor.physics.ground import G_DISARMED, G_NEAR, GE_CRASHED, ground_step
from hexarotor.physics.rotors import (
    B_EXTRAS,
    F_OFF,
    FEEDBACK_EXTRAS,
    body_at,
    faults_at,
    rotor_control_step,
    rotor_physics_step,
    speed_feedback,
    state_at,
)
from hexarotor.physics.state import euler_from_quaternion, sense, write_initial_state
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import Scenario, load_scenario, parse_scenario
from hexarotor.scenario.schema import ScenarioError, read_toml
from hexarotor.vehicle import read_vehicle
from hexarotor.vehicle.model import VEHICLE_BODY

ACTIONS = ("thrust", "correction")
#: Reward scales: position error (m) and attitude error angle (rad) at which each factor of the reward is 1/2.
POSITION_SCALE = 0.1
ATTITUDE_SCALE = 0.2


class HexarotorPhysics(dm_mujoco.Physics):
    """The vehicle's physics with named accessors (SI units; world frame unless stated). Each MuJoCo step is
    preceded by the testbed's rotor stage (the motors and the aerodynamics, hexarotor.physics.rotors) once the task
    has set it (`rotor_stage`)."""

    rotor_stage = None
    #: The fault stage's Λ, set by the task (the actuators have unit gain: the rotor stage applies Λ itself).
    effectiveness_now: np.ndarray | None = None

    def step(self, nstep: int = 1) -> None:
        """`nstep` physics steps, the rotor stage before each."""
        if self.rotor_stage is None:
            super().step(nstep)
            return
        for _ in range(nstep):
            self.rotor_stage()
            super().step(1)

    def _vehicle_ids(self) -> np.ndarray:
        if not hasattr(self, "_ids"):
            self._ids = read_vehicle(self.model.ptr).actuator_ids
        return self._ids

    def position(self) -> np.ndarray:
        """Centre of mass (m)."""
        return self.data.qpos[0:3].copy()

    def velocity(self) -> np.ndarray:
        """Linear velocity (m/s)."""
        return self.data.qvel[0:3].copy()

    def quaternion(self) -> np.ndarray:
        """Attitude as a unit quaternion (w, x, y, z), body to world."""
        return self.data.qpos[3:7].copy()

    def attitude(self) -> np.ndarray:
        """ZYX Euler angles (roll, pitch, yaw) in rad; pitch in [−π/2, π/2]."""
        out = np.empty(3)
        euler_from_quaternion(np.ascontiguousarray(self.data.qpos[3:7]), out)
        return out

    def body_rates(self) -> np.ndarray:
        """Angular velocity in the body frame (rad/s)."""
        return self.data.qvel[3:6].copy()

    def rotor_thrusts(self) -> np.ndarray:
        """The thrust each rotor delivered over the last physics step (N): effectiveness, offsets and the motor
        included."""
        return self.data.actuator_force[self._vehicle_ids()].copy()

    def effectiveness(self) -> np.ndarray:
        """The true Λ of each rotor now (the fault the task applied; all 1 before the task sets it)."""
        if self.effectiveness_now is None:
            return np.ones(self._vehicle_ids().size)
        return self.effectiveness_now.copy()

    def state(self) -> np.ndarray:
        """The testbed's 12-number state: position, velocity, Euler angles, body rates (controllers.state_layout)."""
        out = np.empty(STATE_SIZE)
        sense(self.data.qpos, self.data.qvel, out)
        return out


@dataclass(frozen=True)
class EpisodeDistribution:
    """What `initialize_episode` samples: the scenario's initial state plus a uniform offset of up to
    `position_spread` (m, per axis) and `attitude_spread_deg` (deg, per Euler angle), and a fault from `faults`
    (None: the scenario's own [[faults]], the same every episode)."""

    faults: FaultDistribution | None = None
    position_spread: float = 0.0
    attitude_spread_deg: float = 0.0


class HexarotorTask(base.Task):
    """Track the scenario's references. Action "thrust": the N rotor thrusts (N, newtons; N the airframe's rotor
    count). Action "correction": thrusts added to those the scenario's controller and allocator command (so an
    agent can assist an allocator)."""

    def __init__(self, scenario: Scenario, action: str, episodes: EpisodeDistribution, random=None) -> None:
        super().__init__(random=random)
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {', '.join(ACTIONS)}, got {action!r}")
        self.scenario, self.action, self.episodes = scenario, action, episodes
        self.simulation = build_simulation(scenario)
        vehicle = self.simulation.vehicle
        self.ids = vehicle.actuator_ids
        self.thrust_min, self.thrust_max = vehicle.thrust_min.copy(), vehicle.thrust_max.copy()
        self.dt = self.simulation.control_period
        self.faults = scenario.faults
        self._kernels = {
            "controller": self.simulation.controller.kernel(),
            "allocator": self.simulation.allocator.kernel(),
            "position": self.simulation.position_reference.kernel(),
            "attitude": self.simulation.attitude_reference.kernel(),
            "sensors": self.simulation.sensors.kernel(),
            "disturbance": self.simulation.disturbance.kernel(),
        }
        self.body = -1
        self.reference = np.zeros(REFERENCE_SIZE)
        self.measured = np.zeros(MEASURED_SIZE)  # the state, then the IMU's specific force and its flag
        self.rotor_speeds = np.zeros(vehicle.rotor_count + FEEDBACK_EXTRAS)  # for the plug-ins that ask for it
        self.true_state = np.zeros(STATE_SIZE)  # sensed after each step (and at the start), read before the next
        self.rotors = vehicle.rotor_count
        self.thrust_command = np.zeros(self.rotors)
        self.step_count = 0

    # -- episode ---------------------------------------------------------------------------------------------

    def _sampled_faults(self) -> FaultSchedule:
        distribution = self.episodes.faults
        if distribution is None:
            return self.scenario.faults
        rng = np.random.default_rng(self.random.randint(0, 2**63 - 1, dtype=np.int64))
        fault = sample_fault(distribution, rng, self.rotors)
        document = read_toml(self.scenario.text, self.scenario.source, "scenario")
        document["faults"] = [fault.entry()] if fault is not None else []
        if self.scenario.duration and "duration" not in document:
            document["duration"] = self.scenario.duration
        return parse_scenario(dumps(document), self.scenario.source, airframe=self.scenario.airframe).faults

    def initialize_episode(self, physics: HexarotorPhysics) -> None:
        """Initial state (the scenario's, offset by the spreads), motors at hover thrust, a fault for this
        episode, every plug-in's parameters and state afresh."""
        model, data = physics.model.ptr, physics.data.ptr
        self.body = model.body(VEHICLE_BODY).id
        initial = self.simulation.initial  # (a start on the ground: where the vehicle stands, motors at idle)
        spread = self.episodes.position_spread
        position = np.asarray(initial.position) + self.random.uniform(-spread, spread, 3)
        angles = math.radians(self.episodes.attitude_spread_deg)
        attitude = np.asarray(initial.attitude) + self.random.uniform(-angles, angles, 3)
        write_initial_state(data.qpos, data.qvel, position, attitude, initial.velocity, initial.angular_velocity)
        self._ground = vehicle_ground_row(self.simulation)
        self.crashed = False
        self._contact = mujoco.mjtDisableBit.mjDSBL_CONTACT
        data.xfrc_applied[self.body] = 0.0
        physics_of_rotors = self.simulation.vehicle.rotor_physics
        self.faults = self._sampled_faults().for_rotors(physics_of_rotors.speed_rotors,
                                                        physics_of_rotors.thrust_coefficient)
        self._rotor_row = rotor_row(self.simulation, self.faults)
        self._rotor_aerodynamic = self._rotor_row[body_at(self.rotors) + B_EXTRAS] != 0.0
        self._motor_faults = self._rotor_row[faults_at(self.rotors):state_at(self.rotors)]
        self._disturbance = np.zeros(DISTURBANCE_SIZE)
        self._clipped = np.zeros(self.rotors)
        self.rotor_speed = np.full(self.rotors, np.nan)
        self.effectiveness, self.offset = np.ones(self.rotors), np.zeros(self.rotors)
        ids, qfrc = self.ids, data.qfrc_applied[0:6]
        qfrc[:] = 0.0
        physics.effectiveness_now = self.effectiveness
        physics.rotor_stage = lambda: rotor_physics_step(self._rotor_row, self._clipped, self.effectiveness,
                                                         self.offset, data.qpos, data.qvel, data.ctrl, ids, qfrc,
                                                         self._disturbance)
        self._fault = self.faults.kernel()
        self._fault_row = self._fault.parameters.copy()
        self._rows = {name: spec.parameters.copy() for name, spec in self._kernels.items()}
        self._allocator_state = self._kernels["allocator"].state.copy()
        self.step_count = 0
        mujoco.mj_forward(model, data)
        self._sense(physics)
        self._ground_step(physics)

    def _ground_step(self, physics: HexarotorPhysics) -> None:
        """The ground stage at the control step now (hexarotor.physics.ground): a crash, and contact detection on
        for the physics until the next step while the vehicle is near the floor (the engine steps the model's twin
        then; here the task's own model is switched)."""
        model, data = physics.model.ptr, physics.data.ptr
        if ground_step(self._ground, data.qpos, data.qvel, self.step_count * self.dt, self.dt) == GE_CRASHED:
            self.crashed = True
        if self._ground[G_NEAR] != 0.0:
            model.opt.disableflags &= ~int(self._contact)
        else:
            model.opt.disableflags |= int(self._contact)

    def _sense(self, physics: HexarotorPhysics) -> None:
        """The measured state and the references at the current control step."""
        t = self.step_count * self.dt
        self.true_state = physics.state()
        sensors, kernel = self.simulation.sensors, self._kernels["sensors"]
        if kernel.arguments == 6:  # the onboard suite: its ESC telemetry writes the rotor-speed feedback
            kernel.function(self.true_state, self._draws(sensors.draws), self._rows["sensors"], self.measured,
                            self._rotor_row, self.rotor_speeds)
        else:
            kernel.function(self.true_state, self._draws(sensors.draws), self._rows["sensors"], self.measured)
            speed_feedback(self._rotor_row, self.rotor_speeds)
        self._kernels["position"].function(t, self._rows["position"], self.reference[0:9])
        self._kernels["attitude"].function(t, self._rows["attitude"], self.reference[9:REFERENCE_SIZE])

    def _draws(self, count: int) -> np.ndarray:
        """`count` standard normals from the task's random state, padded with zeros to a whole state row (as the
        engine pads: a kernel without draws may still read its row)."""
        draws = np.zeros(max(STATE_SIZE, count))
        draws[:count] = self.random.standard_normal(count)
        return draws

    # -- one control step ------------------------------------------------------------------------------------

    def before_step(self, action: np.ndarray, physics: HexarotorPhysics) -> None:
        """Fault, disturbance and thrusts for the control step now; the environment then runs the physics."""
        data = physics.data.ptr
        t = self.step_count * self.dt
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise ValueError(f"action: must be {self.rotors} finite numbers (N), got {action!r}") from error
        if action.shape != (self.rotors,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action: must be {self.rotors} finite numbers (N), got {action!r}")
        self._fault.function(t, self._fault_row, self.effectiveness, self.offset, self._motor_faults)
        if self._ground[G_DISARMED] != 0.0:  # landed and disarmed: the motors are cut
            self._motor_faults.reshape(self.rotors, -1)[:, F_OFF] = 1.0
        disturbance = self.simulation.disturbance
        if not isinstance(disturbance, NoDisturbance):
            self._kernels["disturbance"].function(t, self.dt, self.true_state, self._draws(disturbance.draws),
                                                  self._rows["disturbance"], self._disturbance)
            if not self._rotor_aerodynamic:  # else the rotor stage writes it with the aerodynamic wrench
                data.xfrc_applied[self.body] = self._disturbance[:6]
        if self.action == "correction":
            command = self._allocated(self.measured) + action
        else:
            command = action.copy()
        saturated = np.zeros(self.rotors)
        if apply_thrust(command, self.thrust_min, self.thrust_max, self._clipped, saturated) < 0:
            self._clipped[:] = np.clip(np.nan_to_num(command), self.thrust_min, self.thrust_max)
        rotor_control_step(self._rotor_row, self._clipped, self.rotor_speed)
        self.thrust_command = command

    def _allocated(self, measured: np.ndarray) -> np.ndarray:
        """The scenario's controller and allocator on the measured state: λ (N), before the limits."""
        rotation = np.empty((3, 3))
        rotation_from_euler(measured[6:9], rotation)
        controller, allocator = self._kernels["controller"], self._kernels["allocator"]
        wrench, xi = np.empty(6), np.empty(6)
        errors = np.empty(sum(width for _, width in self.simulation.controller.error_fields))
        asked = (self.rotor_speeds,)  # for a kernel that asks for the rotor-speed feedback
        controller.function(measured, rotation, self.reference, self._rows["controller"], wrench, xi, errors,
                            *asked[:controller.arguments - CONTROLLER_ARGUMENTS])
        thrust, estimate = np.empty(self.rotors), np.empty(self.rotors)
        allocator.function(wrench, xi, self.dt, self._rows["allocator"], self._allocator_state, self.effectiveness,
                           measured, thrust, estimate, *asked[:allocator.arguments - ALLOCATION_ARGUMENTS])
        return thrust

    def after_step(self, physics: HexarotorPhysics) -> None:
        self.step_count += 1
        self._sense(physics)
        self._ground_step(physics)

    # -- what the agent sees ---------------------------------------------------------------------------------

    def action_spec(self, physics: HexarotorPhysics) -> specs.BoundedArray:
        """Thrusts (N) within the rotors' range, or corrections spanning it both ways."""
        if self.action == "thrust":
            return specs.BoundedArray((self.rotors,), np.float64, self.thrust_min, self.thrust_max, name="thrust")
        span = self.thrust_max - self.thrust_min
        return specs.BoundedArray((self.rotors,), np.float64, -span, span, name="thrust_correction")

    def get_observation(self, physics: HexarotorPhysics) -> OrderedDict:
        """The measured state (the sensor model's), the references now, and the delivered thrusts."""
        return OrderedDict(
            position=self.measured[0:3].copy(),
            velocity=self.measured[3:6].copy(),
            attitude=self.measured[6:9].copy(),
            body_rates=self.measured[9:12].copy(),
            quaternion=physics.quaternion(),
            rotor_thrusts=physics.rotor_thrusts(),
            reference=self.reference.copy(),
        )

    def observation_spec(self, physics: HexarotorPhysics) -> OrderedDict:
        """Shapes, and bounds where there are any (docs/env.md has the units)."""
        array = lambda n, name: specs.Array((n,), np.float64, name=name)  # noqa: E731
        return OrderedDict(
            position=array(3, "position"),
            velocity=array(3, "velocity"),
            attitude=array(3, "attitude"),
            body_rates=array(3, "body_rates"),
            quaternion=specs.BoundedArray((4,), np.float64, -1.0, 1.0, name="quaternion"),
            rotor_thrusts=array(self.rotors, "rotor_thrusts"),
            reference=array(REFERENCE_SIZE, "reference"),
        )

    def get_reward(self, physics: HexarotorPhysics) -> float:
        """1 / (1 + (|e_x| / 0.1 m)²) · 1 / (1 + (φ / 0.2 rad)²), with e_x the true position error and φ the angle
        of the rotation from the true attitude to the desired one: 1 on the reference, 1/2 at 0.1 m (or 0.2 rad),
        in (0, 1], never vanishingly small."""
        error = float(np.linalg.norm(self.reference[0:3] - physics.position()))
        angle = self.attitude_error(physics)
        return 1.0 / (1.0 + (error / POSITION_SCALE) ** 2) / (1.0 + (angle / ATTITUDE_SCALE) ** 2)

    def attitude_error(self, physics: HexarotorPhysics) -> float:
        """The angle (rad) of R_dᵀR, R the true attitude."""
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, physics.quaternion())
        cosine = 0.5 * (float(self.reference[18:27] @ rotation) - 1.0)
        return math.acos(min(1.0, max(-1.0, cosine)))

    def get_termination(self, physics: HexarotorPhysics) -> float | None:
        """0 (end, no future reward) once the position error exceeds the scenario's divergence limit, or the vehicle
        crashed on the floor (hexarotor.physics.ground)."""
        error = np.linalg.norm(self.reference[0:3] - physics.position())
        if self.crashed or not (error <= self.scenario.divergence_limit and np.all(np.isfinite(physics.data.qpos))):
            return 0.0
        return None


def _fault_distribution(faults: Any) -> FaultDistribution | None:
    if faults is None or isinstance(faults, FaultDistribution):
        return faults
    if isinstance(faults, str):
        return load_campaign(faults).faults
    raise ScenarioError(f"faults: a campaign name or file, or a FaultDistribution, got {type(faults).__name__}")


def load(scenario: str | Scenario, action: str = "thrust", seed: int | None = None, faults: Any = None,
         position_spread: float = 0.0, attitude_spread_deg: float = 0.0, vehicle: str | None = None,
         **overrides: Any) -> control.Environment:
    """The environment of `scenario` (a shipped name, a file, or a Scenario), flown by `vehicle` (an airframe's
    name or file) instead of the scenario's own when given. `faults`: None (the scenario's own),
    a campaign (name or file) whose [faults] distribution is sampled at every episode, or a FaultDistribution.
    `seed` seeds the task's random state (initial state, fault, sensor and wind draws). `overrides` replace
    Scenario fields (e.g. duration=2.0, allocation="robust"). Episode length: the scenario's duration; one
    environment step: one control period."""
    if not isinstance(scenario, Scenario):
        if not isinstance(scenario, (str, os.PathLike)):
            raise ScenarioError(f"scenario: a shipped scenario's name, a file or a Scenario, got {scenario!r}")
        scenario = load_scenario(str(scenario), vehicle=vehicle)
    elif vehicle is not None:
        scenario = load_scenario(str(scenario.path) if scenario.path else scenario.name, vehicle=vehicle)
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or not 0 <= seed < 2**32):
        raise ScenarioError(f"seed: must be None or an integer in [0, 2³²), got {seed!r}")
    for name, value in (("position_spread", position_spread), ("attitude_spread_deg", attitude_spread_deg)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ScenarioError(f"{name}: must be a number, got {value!r}")
    known = {f.name for f in fields(Scenario)} - {"path", "text"}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ScenarioError(f"{', '.join(unknown)}: not a scenario setting (allowed: {', '.join(sorted(known))})")
    if "allocation" in overrides:
        scenario = scenario.with_allocation(overrides.pop("allocation"))
    if "controller" in overrides:
        scenario = scenario.with_controller(overrides.pop("controller"))
    if "duration" in overrides:
        duration = overrides.pop("duration")
        if isinstance(duration, bool) or not isinstance(duration, (int, float, np.floating, np.integer)):
            raise ScenarioError(f"duration: must be a number of seconds, got {duration!r}")
        scenario = scenario.with_duration(float(duration))
    if overrides:  # other fields are taken as given: a Scenario's own types (see hexarotor.scenario.parse.Scenario)
        scenario = replace(scenario, **overrides)
    if action not in ACTIONS:
        raise ScenarioError(f"action: must be one of {', '.join(ACTIONS)}, got {action!r}")
    if not (math.isfinite(position_spread) and position_spread >= 0.0):
        raise ScenarioError(f"position_spread: must be a number ≥ 0 (m), got {position_spread!r}")
    if not (math.isfinite(attitude_spread_deg) and 0.0 <= attitude_spread_deg <= 180.0):
        raise ScenarioError(f"attitude_spread_deg: must be in [0, 180] (deg), got {attitude_spread_deg!r}")
    episodes = EpisodeDistribution(_fault_distribution(faults), position_spread, attitude_spread_deg)
    task = HexarotorTask(scenario, action, episodes, random=seed)
    physics = HexarotorPhysics.from_model(dm_mujoco.wrapper.MjModel(task.simulation.model))
    substeps = task.simulation.substeps
    return control.Environment(physics, task, time_limit=scenario.duration, n_sub_steps=substeps,
                               legacy_step=False)
