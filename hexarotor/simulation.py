"""The closed loop: sense → reference → controller → allocator → thrust limits → faults → MuJoCo → log.

Every control step writes one row of a preallocated workspace in place (the controller and allocator write
straight into views of it) and copies it into the current log chunk; a full chunk goes to the sinks.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np
from numba import njit

from hexarotor.actuation import apply_thrust
from hexarotor.controllers.allocation.base import Allocator
from hexarotor.controllers.controller import Controller
from hexarotor.disturbances import Disturbance, NoDisturbance
from hexarotor.events import Event, EventRecord
from hexarotor.faults import FaultSchedule
from hexarotor.log import DEFAULT_ERROR_FIELDS, REFERENCE_FIELDS, STATE_FIELDS, LogChunk, LogLayout
from hexarotor.metrics import Metrics, MetricsAccumulator
from hexarotor.model import VEHICLE_BODY
from hexarotor.references import Reference
from hexarotor.state import SINGULARITY_COS_THETA, euler_from_quaternion, quaternion_from_euler, sense
from hexarotor.stopping import STOP
from hexarotor.vehicle import VehicleProperties, read_vehicle

#: MuJoCo warnings of one step kept as events (a diverging state raises several at once).
MAX_WARNINGS_PER_STEP = 3
CHUNK_ROWS = 5000  # 5 s at 1 kHz, ≈5 MB: large enough to make streaming to Rerun cheap per row


@dataclass(frozen=True)
class InitialState:
    """Initial position (world, m), velocity (world, m/s), attitude (ZYX Euler, rad), body rates (rad/s)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SimulationSettings:
    """Timing (s, Hz) and run limits. `sensor_noise`: standard deviations of the 12 measured state values
    (position m, velocity m/s, attitude rad, body rates rad/s), drawn from a generator seeded with `seed`."""

    duration: float
    control_rate: float = 1000.0
    divergence_limit: float = 50.0
    seed: int = 0
    sensor_noise: tuple[float, ...] = (0.0,) * 12
    chunk_rows: int = CHUNK_ROWS


@dataclass(frozen=True)
class RunResult:
    """How a run ended (`completed`, `diverged`, `interrupted` by Ctrl-C or `terminated` by SIGTERM/SIGHUP), what
    happened (the first events of each kind, and per kind how many more were left out) and its metrics."""

    status: str
    steps: int
    sim_time_s: float
    wall_time_s: float
    events: tuple[Event, ...]
    metrics: Metrics
    events_omitted: dict[str, int] = field(default_factory=dict)

    @property
    def diverged(self) -> bool:
        """True when the run was stopped for divergence."""
        return self.status == "diverged"


class LogSink(Protocol):
    """Receives the log as it is written: every full (and the last partial) chunk, and every event."""

    def add(self, chunk: LogChunk) -> None:
        """A chunk of consecutive rows; it is reused after the call returns, so copy what you keep."""

    def event(self, event: Event) -> None:
        """An event, in time order with the chunks."""


class Workspace:
    """One log row, shared in place by the step kernels, plus the scratch they need."""

    def __init__(self, error_fields: tuple[tuple[str, int], ...] = DEFAULT_ERROR_FIELDS) -> None:
        self.layout = LogLayout(error_fields=error_fields)
        self.row = np.zeros(self.layout.width)
        for name, columns in self.layout.columns.items():
            setattr(self, name, self.row[columns])
        self.state = self.row[self.layout.span(STATE_FIELDS)]
        self.reference = self.row[self.layout.span(REFERENCE_FIELDS)]
        self.position_reference = self.reference[0:9]
        self.attitude_reference = self.reference[9:18]
        self.errors = self.row[self.layout.span(name for name, _ in error_fields)]
        self.measured_state = np.zeros(12)
        self.rotation = np.zeros((3, 3))
        self.adaptation_signal = np.zeros(6)
        self.effectiveness[:] = 1.0


#: Fields whose first column `complete_row` needs, in the order of its `offsets` argument.
ROW_OFFSET_FIELDS = (
    "time", "position", "reference_position", "wrench_delivered", "thrust_delivered",
    "lyapunov_baseline", "lyapunov", "adaptation_norm",
)


@njit(cache=True)
def complete_row(
    row: np.ndarray, offsets: np.ndarray, t: float, allocation_matrix: np.ndarray, actuator_force: np.ndarray,
    actuator_ids: np.ndarray, lyapunov_baseline: float, parameter_energy: float, allocator_state: np.ndarray,
    chunk: np.ndarray, index: int,
) -> float:
    """Fill the row's derived columns (time, delivered thrust and wrench, V₀, V, ‖Θ̂‖), copy it with the
    allocator state into chunk[index] and return the position error norm |X_d − X| (m)."""
    time_at, position_at, reference_at = offsets[0], offsets[1], offsets[2]
    wrench_at, thrust_at = offsets[3], offsets[4]
    row[time_at] = t
    for i in range(6):
        row[thrust_at + i] = actuator_force[actuator_ids[i]]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += allocation_matrix[i, j] * row[thrust_at + j]
        row[wrench_at + i] = acc
    row[offsets[5]] = lyapunov_baseline
    row[offsets[6]] = lyapunov_baseline + parameter_energy
    norm = 0.0
    for v in allocator_state:
        norm += v * v
    row[offsets[7]] = math.sqrt(norm)
    width = row.shape[0]
    for i in range(width):
        chunk[index, i] = row[i]
    for i in range(allocator_state.shape[0]):
        chunk[index, width + i] = allocator_state[i]
    error = 0.0
    for i in range(3):
        error += (row[reference_at + i] - row[position_at + i]) ** 2
    return math.sqrt(error)


@dataclass
class Simulation:
    """One closed-loop run of the vehicle in `model` (each run needs its own model: faults edit its gains)."""

    model: mujoco.MjModel
    controller: Controller
    allocator: Allocator
    position_reference: Reference
    attitude_reference: Reference
    faults: FaultSchedule
    initial: InitialState
    settings: SimulationSettings
    workspace: Workspace = field(default_factory=Workspace)
    parameter_energy: Callable[[np.ndarray], float] | None = None
    disturbance: Disturbance = field(default_factory=NoDisturbance)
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
        self.steps = math.floor(self.settings.duration * self.settings.control_rate + 1e-9)
        if self.steps < 1:
            raise ValueError(
                f"duration {self.settings.duration:g} s is shorter than one control period "
                f"({self.control_period:g} s at {self.settings.control_rate:g} Hz)"
            )
        error_fields = getattr(self.controller, "error_fields", DEFAULT_ERROR_FIELDS)
        if self.workspace.layout.error_fields != error_fields:  # the controller names its own error columns
            self.workspace = Workspace(error_fields)
        self.layout = LogLayout(self.allocator.internal_state().size, error_fields)
        if getattr(self.allocator, "knows_effectiveness", False):  # the oracle: the true Λ, as injected
            self.allocator.observe_effectiveness(self.workspace.effectiveness)
        if not self.disturbance.constant:
            raise ValueError("time-varying disturbances need the batched engine (not yet available)")
        # NaNs propagate to our divergence check instead of MuJoCo silently resetting the state.
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.data = mujoco.MjData(self.model)

    def _reset(self) -> None:
        model, data, initial = self.model, self.data, self.initial
        mujoco.mj_resetData(model, data)
        data.qpos[0:3] = initial.position
        data.qpos[3:7] = quaternion_from_euler(np.asarray(initial.attitude))
        data.qvel[0:3] = initial.velocity
        data.qvel[3:6] = initial.angular_velocity
        model.actuator_gainprm[self.vehicle.actuator_ids, 0] = 1.0
        if model.na:
            # Motors start spinning at hover thrust.
            hover = np.clip(self.vehicle.hover_thrust(), self.vehicle.thrust_min, self.vehicle.thrust_max)
            data.act[self.model.actuator_actadr[self.vehicle.actuator_ids]] = hover
        self.disturbance.wrench(0.0, data.xfrc_applied[self.model.body(VEHICLE_BODY).id])
        mujoco.mj_forward(model, data)
        self.allocator.reset()

    def _reexpressed_initial_attitude(self) -> str | None:
        """A message when the initial attitude has no unique ZYX angles as given (pitch beyond ±90°)."""
        read_back = np.empty(3)
        euler_from_quaternion(self.data.qpos[3:7], read_back)
        given = np.asarray(self.initial.attitude)
        if np.max(np.abs(np.angle(np.exp(1j * (read_back - given))))) <= 1e-6:
            return None
        return ("initial attitude ({:.1f}, {:.1f}, {:.1f}) deg has pitch beyond ±90°; ".format(*np.degrees(given))
                + "its ZYX angles read back as ({:.1f}, {:.1f}, {:.1f}) deg".format(*np.degrees(read_back)))

    def run(self, sinks: Sequence[LogSink] = (), progress: Callable[[float], None] | None = None) -> RunResult:
        """Run to the end (or divergence, or Ctrl-C) and stream the log to `sinks`. Returns the result."""
        self._reset()
        settings, vehicle, ws = self.settings, self.vehicle, self.workspace
        metrics = MetricsAccumulator(settings.control_rate, self.faults.first_start)
        sinks = (metrics, *sinks)
        events = EventRecord()

        def emit(t: float, kind: str, message: str) -> None:
            event = Event(round(t, 9), kind, message)
            events.add(event)
            for sink in sinks[1:]:
                sink.event(event)

        chunk = LogChunk(self.layout, settings.chunk_rows)

        def flush() -> None:
            try:
                for sink in sinks:
                    sink.add(chunk)
            finally:  # a sink that raises must not be handed the same rows again
                chunk.index += 1
                chunk.rows = 0

        rng = np.random.default_rng(settings.seed)
        noise_std = np.asarray(settings.sensor_noise, dtype=np.float64)
        noisy = bool(np.any(noise_std > 0.0))
        noise = np.zeros((settings.chunk_rows, 12))

        # Hot loop: everything bound to locals, one numba call per stage, no allocation per step.
        model, data = self.model, self.data
        qpos, qvel, ctrl, actuator_force = data.qpos, data.qvel, data.ctrl, data.actuator_force
        gainprm = model.actuator_gainprm
        mj_step = mujoco.mj_step
        substeps = self.substeps
        dt = self.control_period
        ids = vehicle.actuator_ids
        matrix = vehicle.allocation_matrix
        thrust_min, thrust_max = vehicle.thrust_min, vehicle.thrust_max
        state, measured, rotation = ws.state, ws.measured_state, ws.rotation
        position_reference, attitude_reference = ws.position_reference, ws.attitude_reference
        reference, errors, wrench, xi = ws.reference, ws.errors, ws.wrench_desired, ws.adaptation_signal
        command, estimate, saturated, effectiveness = (
            ws.thrust_command, ws.effectiveness_estimate, ws.saturated, ws.effectiveness
        )
        row, chunk_data = ws.row, chunk.data
        offsets = np.array([ws.layout.columns[name].start for name in ROW_OFFSET_FIELDS], dtype=np.int64)
        evaluate_position = self.position_reference.evaluate
        evaluate_attitude = self.attitude_reference.evaluate
        compute = self.controller.compute
        allocate = self.allocator.allocate
        inject = self.faults.inject
        allocator_state = self.allocator.internal_state()
        energy = self.parameter_energy
        limit = settings.divergence_limit
        pending = self.faults.events()
        next_event = pending[0][0] if pending else math.inf
        saturation_mask = 0
        singular = False
        status = "completed"
        steps_done = 0
        report_every = max(1, self.steps // 20)

        stop = STOP
        stopped = False
        emit(0.0, "run_start", f"{self.name} with {self.allocator.name} allocation: {self.steps} control steps of "
                               f"{dt * 1e3:g} ms, {substeps} physics step(s) each")
        reexpressed = self._reexpressed_initial_attitude()
        if reexpressed:
            emit(0.0, "euler_reexpressed", reexpressed)
        wall_start = time.perf_counter()
        stop.install()
        stop.finishing = False
        # MuJoCo's warnings (a state gone to NaN, say) become events instead of stderr lines and MUJOCO_LOG.TXT.
        warnings: list[str] = []
        previous_warning = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(warnings.append)
        try:
            for k in range(self.steps):
                t = k * dt
                if stop.requested:
                    status, stopped = stop.status, True
                    emit(t, status, stop.reason)
                    break
                slot = chunk.rows
                if noisy and slot == 0:
                    noise[:] = rng.standard_normal((settings.chunk_rows, 12)) * noise_std
                cos_theta = sense(qpos, qvel, noise[slot], state, measured, rotation)
                if cos_theta < 0.0:
                    status = "diverged"
                    emit(t, "diverged", "state is not finite")
                    break
                if (cos_theta < SINGULARITY_COS_THETA) != singular:
                    singular = not singular
                    if singular:
                        emit(t, "euler_singularity", f"pitch {math.degrees(state[7]):.3f} deg: |cos θ| < 1e-3")
                    else:
                        emit(t, "euler_singularity_end", f"pitch {math.degrees(state[7]):.3f} deg")
                while t >= next_event - 1e-12:
                    emit(*pending.pop(0))
                    next_event = pending[0][0] if pending else math.inf
                evaluate_position(t, position_reference)
                evaluate_attitude(t, attitude_reference)
                v0 = compute(measured, rotation, reference, wrench, xi, errors)
                inject(t, ids, effectiveness, gainprm)
                allocate(wrench, xi, dt, command, estimate)
                mask = apply_thrust(command, thrust_min, thrust_max, ids, ctrl, saturated)
                if mask < 0:
                    status = "diverged"
                    emit(t, "diverged", "thrust command is not finite (or beyond 1e9 N)")
                    break
                if mask != saturation_mask:
                    for i in range(6):
                        bit = 1 << i
                        if (mask ^ saturation_mask) & bit:
                            kind = "saturation_start" if mask & bit else "saturation_end"
                            emit(t, kind, f"rotor {i + 1}: command {command[i]:.3f} N")
                    saturation_mask = mask
                extra = energy(effectiveness) if energy is not None else 0.0
                for _ in range(substeps):
                    mj_step(model, data)
                if warnings:
                    for warning in warnings[:MAX_WARNINGS_PER_STEP]:
                        emit(t, "mujoco_warning", warning)
                    warnings.clear()
                error = complete_row(
                    row, offsets, t, matrix, actuator_force, ids, v0, extra, allocator_state, chunk_data, slot
                )
                chunk.rows = slot + 1
                steps_done = k + 1
                if chunk.rows == settings.chunk_rows:
                    flush()
                if not error <= limit:
                    status = "diverged"
                    emit(t, "diverged", f"position error {error:.6g} m exceeds the limit of {limit:g} m")
                    break
                if progress is not None and steps_done % report_every == 0:
                    progress(steps_done / self.steps)
        except KeyboardInterrupt:
            status = stop.status
            if not stopped:  # a second signal while the first one's event is already written adds nothing
                emit(steps_done * dt, status, stop.reason)
        finally:
            stop.finishing = True  # from here on a further signal must not cost the results being written
            stop.uninstall()
            mujoco.set_mju_user_warning(previous_warning)
            if chunk.rows:
                flush()
        wall_time = time.perf_counter() - wall_start
        result_metrics = metrics.result()
        post_fault = result_metrics.post_fault_position_rms_m
        if steps_done:
            headline = (f"position RMS {result_metrics.position_rms_m:.4g} m, "
                        + (f"post-fault RMS {post_fault:.4g} m, " if post_fault is not None else "")
                        + f"last 5 s RMS {result_metrics.final_position_rms_m:.4g} m")
        else:
            headline = "no control step was logged"
        emit(steps_done * dt, "run_end", f"{status} after {steps_done * dt:.3f} s: {headline}")
        return RunResult(status, steps_done, steps_done * dt, wall_time, tuple(events.kept), result_metrics,
                         dict(events.omitted))
