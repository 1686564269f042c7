"""One vehicle's flight, described: model, controller, allocator, references, faults, disturbance, initial state
and settings; the result of flying it; and the log-sink interface. The flying itself is the batched engine's
(hexarotor.engine), which flies any number of these in lockstep.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from hexarotor.control.references import Reference
from hexarotor.controllers.allocation.base import Allocator
from hexarotor.controllers.controller import Controller
from hexarotor.engine.events import Event
from hexarotor.engine.flight import BatchFlight
from hexarotor.engine.log import DEFAULT_ERROR_FIELDS, LogChunk, LogLayout
from hexarotor.engine.result import RunResult
from hexarotor.faults.schedule import FaultSchedule
from hexarotor.physics.disturbances import Disturbance, NoDisturbance
from hexarotor.physics.sensors import GaussianSensors, SensorModel
from hexarotor.physics.state import euler_from_quaternion
from hexarotor.vehicle import VehicleProperties, read_vehicle

#: MuJoCo warnings of one step kept as events (a diverging state raises several at once).
MAX_WARNINGS_PER_STEP = 3
CHUNK_ROWS = 5000  # 5 s at 1 kHz, ≈5 MB: large enough to make streaming to Rerun cheap per row


def control_steps(duration: float, control_rate: float) -> int:
    """How many control steps a flight of `duration` s at `control_rate` Hz has (at t = 0, 1/rate, …; the round-off
    of duration · rate forgiven)."""
    return math.floor(duration * control_rate + 1e-9)


def last_control_time(duration: float, control_rate: float) -> float:
    """The time (s) of the flight's last control step: a fault that starts later is never flown."""
    return (control_steps(duration, control_rate) - 1) / control_rate


@dataclass(frozen=True)
class InitialState:
    """Initial position (world, m), velocity (world, m/s), attitude (ZYX Euler, rad), body rates (rad/s);
    `on_ground`: standing on its gear with the motors at idle (the position is then where it stands)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    on_ground: bool = False


@dataclass(frozen=True)
class SimulationSettings:
    """Timing (s, Hz) and run limits; `seed` seeds the vehicle's generator (its sensor model's draws);
    `disarm_after_landing` (s; inf: never) cuts the motors that long after the vehicle has landed; `floor` False:
    no floor (the vehicle flies through z = 0)."""

    duration: float
    control_rate: float = 1000.0
    divergence_limit: float = 50.0
    seed: int = 0
    chunk_rows: int = CHUNK_ROWS
    disarm_after_landing: float = math.inf
    floor: bool = True


class LogSink(Protocol):
    """Receives the log as it is written: every full (and the last partial) chunk, and every event."""

    def add(self, chunk: LogChunk) -> None:
        """A chunk of consecutive rows; it is reused after the call returns, so copy what you keep."""

    def event(self, event: Event) -> None:
        """An event, in time order with the chunks."""


@dataclass
class Simulation:
    """One vehicle's flight, described: its model (physics shared with the rest of its batch), plug-ins, faults,
    initial state and settings. `run` flies it as a batch of one. The true effectiveness reaches an allocator that
    `knows_effectiveness` inside the engine's kernel."""

    model: mujoco.MjModel
    controller: Controller
    allocator: Allocator
    position_reference: Reference
    attitude_reference: Reference
    faults: FaultSchedule
    initial: InitialState
    settings: SimulationSettings
    disturbance: Disturbance = field(default_factory=NoDisturbance)
    sensors: SensorModel = field(default_factory=GaussianSensors)
    name: str = "run"

    def __post_init__(self) -> None:
        self.vehicle: VehicleProperties = read_vehicle(self.model)
        physics_rate = 1.0 / self.model.opt.timestep
        substeps = physics_rate / self.settings.control_rate
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise ValueError(
                f"control rate {self.settings.control_rate:g} Hz must divide the physics rate {physics_rate:g} Hz"
            )
        self.substeps = round(substeps)
        self.control_period = 1.0 / self.settings.control_rate
        self.steps = control_steps(self.settings.duration, self.settings.control_rate)
        if self.steps < 1:
            raise ValueError(
                f"duration {self.settings.duration:g} s is shorter than one control period "
                f"({self.control_period:g} s at {self.settings.control_rate:g} Hz)"
            )
        # The log's columns: the controller names its own error fields; the allocator's state follows the row.
        error_fields = getattr(self.controller, "error_fields", DEFAULT_ERROR_FIELDS)
        self.layout = LogLayout(self.allocator.internal_state().size, error_fields, self.vehicle.rotor_count,
                                tuple(getattr(self.sensors, "log_columns", ())))
        if self.faults.rotor_count != self.vehicle.rotor_count:
            raise ValueError(f"the fault schedule is for {self.faults.rotor_count} rotors, the vehicle has "
                             f"{self.vehicle.rotor_count}")
        # NaNs propagate to our divergence check instead of MuJoCo silently resetting the state.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET

    def reexpressed_initial_attitude(self, quat: np.ndarray) -> str | None:
        """A message when the initial attitude, set as the quaternion `quat` (w, x, y, z), has no unique ZYX angles
        as given (pitch beyond ±90°)."""
        read_back = np.empty(3)
        euler_from_quaternion(quat, read_back)
        given = np.asarray(self.initial.attitude)
        if np.max(np.abs(np.angle(np.exp(1j * (read_back - given))))) <= 1e-6:
            return None
        return ("initial attitude ({:.1f}, {:.1f}, {:.1f}) deg has pitch beyond ±90°; ".format(*np.degrees(given))
                + "its ZYX angles read back as ({:.1f}, {:.1f}, {:.1f}) deg".format(*np.degrees(read_back)))

    def run(self, sinks: Sequence[LogSink] = (), progress: Callable[[float], None] | None = None) -> RunResult:
        """Fly to the end (or divergence, or a stop signal) and stream the log to `sinks`: a batch of one on the
        batched engine (hexarotor.engine). Returns the result."""
        return BatchFlight([self]).run([list(sinks)], progress)[0]
