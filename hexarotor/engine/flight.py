"""BatchFlight: many vehicles flown in lockstep on one MuJoCo batch (hexarotor.engine.mjbatch), each control step one
call that runs, on the batch's threads and per block of vehicles, the generated step kernel (sense → references →
controller → faults → allocator → limits → log row) and then those vehicles' physics.
A vehicle that diverges stops on its own; the others fly on. Each vehicle's log is the one it would have flown
alone, bit for bit. The step kernel is generated (hexarotor.engine.codegen); the rows it reads are laid out by
hexarotor.engine.layout from the rotor count N.
"""

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import mujoco
import numpy as np

import hexarotor.engine.codegen as codegen
from hexarotor.controllers.allocation.base import no_energy
from hexarotor.engine.codegen import (
    EV_BATTERY_EMPTY,
    EV_DIVERGED_ERROR,
    EV_DIVERGED_STATE,
    EV_DIVERGED_THRUST,
    EV_GROUND,
    EV_ISOLATED,
    EV_SATURATION,
    EV_SINGULAR,
    EV_SINGULAR_END,
    step_kernel,
)
from hexarotor.engine.events import Event, EventRecord
from hexarotor.engine.frame import KERNEL_RAISED, StepFrame
from hexarotor.engine.layout import (
    ACTIVE,
    ACTIVE_BASE,
    ALLOCATION_BLOCK,
    ALLOCATION_KIND,
    ATTITUDE_BLOCK,
    ATTITUDE_KIND,
    CONTACT,
    CONTROLLER_BLOCK,
    CONTROLLER_KIND,
    DISTURBANCE_BLOCK,
    DISTURBANCE_DRAWS,
    DISTURBANCE_KIND,
    DROPPED,
    EVENTS,
    FAULT_BLOCK,
    FAULT_KIND,
    GROUND_BLOCK,
    IDS,
    ISOLATED,
    LAYOUT_SIZE,
    MASK,
    OFFSETS,
    PENDING,
    POSITION_BLOCK,
    POSITION_KIND,
    ROTOR_BLOCK,
    SENSOR_BLOCK,
    SENSOR_KIND,
    SENSOR_LOG,
    SINGULAR,
    STATE_BLOCK,
    STEPS_DONE,
    STEPS_TOTAL,
    WorkLayout,
    event_capacity,
    int_width,
)
from hexarotor.engine.log import REFERENCE_FIELDS, STATE_FIELDS, LogChunk, LogLayout
from hexarotor.engine.metrics import (
    FINAL_WINDOW,
    MetricsAccumulator,
    PooledAccumulation,
    accumulate_batch,
    final_window,
    metric_columns,
    sums_size,
)
from hexarotor.engine.mjbatch import MjBatch
from hexarotor.engine.result import RunResult
from hexarotor.engine.stopping import STOP
from hexarotor.io.number_text import fixed
from hexarotor.physics import ground as ground_stage
from hexarotor.physics.disturbances import NoDisturbance
from hexarotor.physics.ground import contact_model, crash_message, crash_record, ground_row
from hexarotor.physics.sensors import STATE_SIZE
from hexarotor.physics.state import SINGULARITY_COS_THETA, quaternion_from_euler, write_initial_state
from hexarotor.vehicle.builder import ROOT_JOINT, VEHICLE_BODY

#: Steps a batch of one flies inside numba before Python looks for stop signals (≈3 ms).
POLL_STEPS = 256
#: Log rows held at once by a batch, over all its vehicles (≈ 50 MB of chunk).
CHUNK_BUDGET = 50_000
#: Vehicles a call on MuJoCo's threads steps at once (≈20 µs of kernel and ≈80 µs of physics): small enough that
#: the threads share the work evenly and a block's rows stay in its core's cache, large enough that the call per
#: block costs nothing.
BLOCK = 16


def _same_physics(a: mujoco.MjModel, b: mujoco.MjModel) -> bool:
    fields = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "site_pos", "site_quat", "actuator_gear",
              "actuator_gainprm", "actuator_dynprm", "actuator_dyntype", "actuator_ctrlrange", "actuator_ctrllimited",
              "numeric_data", "dof_damping", "geom_pos", "geom_size", "pair_geom1", "pair_geom2")
    if a.opt.timestep != b.opt.timestep or a.opt.integrator != b.opt.integrator:
        return False
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)


def _kinds(specs: list[tuple[tuple[str, str], ...]]) -> tuple[list[tuple[tuple[str, str], ...]], list[int]]:
    distinct: list[tuple[tuple[str, str], ...]] = []
    kinds = []
    for names in specs:
        if names not in distinct:
            distinct.append(names)
        kinds.append(distinct.index(names))
    return distinct, kinds


def rotor_row(simulation, faults=None) -> np.ndarray:
    """The rotor stage's row of a vehicle (hexarotor.physics.rotors): the true rotors, motors at hover thrust (at
    idle for a flight that starts on the ground), room for the delays of `faults` (default: the simulation's)."""
    vehicle = simulation.vehicle
    physics = vehicle.rotor_physics
    faults = simulation.faults if faults is None else faults
    initial = vehicle.idle_thrust() if simulation.initial.on_ground else vehicle.hover_thrust()
    return physics.row(simulation.model.opt.timestep, vehicle.thrust_min, vehicle.thrust_max,
                       initial, faults.delay_capacity,
                       aerodynamic=physics.aerodynamic or faults.needs_aerodynamic_stage)


def vehicle_ground_row(simulation) -> np.ndarray:
    """The ground stage's row of a vehicle (hexarotor.physics.ground): its landing gear and rotor hubs, its ground
    state at the start (no gear, so no floor, in a scenario without one)."""
    initial = simulation.initial
    attitude = np.empty(9)
    mujoco.mju_quat2Mat(attitude, quaternion_from_euler(np.asarray(initial.attitude)))
    gear = simulation.vehicle.landing_gear if simulation.settings.floor else None
    return ground_row(gear, simulation.vehicle.rotor_positions,
                      np.asarray(initial.position), attitude.reshape(3, 3),
                      simulation.settings.disarm_after_landing)


class _DataView:
    """A batch of one MjData, with a batch's `bind(name)` → (1, …) arrays (of any MjData field, where a batch of
    several binds only the state fields)."""

    def __init__(self, data: mujoco.MjData) -> None:
        self.data = data

    def bind(self, name: str) -> np.ndarray:
        return getattr(self.data, name)[None]


class BatchFlight:
    """Vehicles (each a `hexarotor.engine.simulation.Simulation`: model, plug-ins, faults, initial state, settings)
    flown in lockstep. All share one model structure and physics (faults differ in each vehicle's rotor stage), the
    rotor count, the control period and the log's chunk size; each has its own duration, seed,
    plug-ins and parameters."""

    def __init__(self, simulations: Sequence, threads: int = 1) -> None:
        if not simulations:
            raise ValueError("a batch needs at least one vehicle")
        self.simulations = list(simulations)
        first = self.simulations[0]
        for other in self.simulations[1:]:
            if not _same_physics(first.model, other.model):
                raise ValueError("vehicles of one batch must share their model's physics (faults may differ)")
            if (other.substeps, other.control_period, other.settings.chunk_rows) != (
                    first.substeps, first.control_period, first.settings.chunk_rows):
                raise ValueError("vehicles of one batch must share the control period and the chunk size")
            if other.layout.error_fields != first.layout.error_fields:
                raise ValueError("vehicles of one batch must log the same controller error columns")
        self.threads = threads
        if first.model.joint(ROOT_JOINT).dofadr[0] != 0:  # the rotor stage writes qfrc_applied[0:6]
            raise ValueError(f"the vehicle's free joint {ROOT_JOINT!r} must be the model's first joint")
        n = len(self.simulations)
        controllers = [s.controller.kernel() for s in self.simulations]
        # An allocator without adaptive parameters may leave out its energy (the adaptive part of V): zero.
        allocators = [spec if spec.energy is not None else replace(spec, energy=no_energy)
                      for spec in (s.allocator.kernel() for s in self.simulations)]
        positions = [s.position_reference.kernel() for s in self.simulations]
        attitudes = [s.attitude_reference.kernel() for s in self.simulations]
        sensors = [s.sensors.kernel() for s in self.simulations]
        faults = [s.faults.kernel() for s in self.simulations]
        disturbances = [s.disturbance.kernel() for s in self.simulations]
        stages, kinds = {}, {}
        for stage, specs in (("controller", controllers), ("allocation", allocators), ("position", positions),
                             ("attitude", attitudes), ("sensors", sensors), ("faults", faults),
                             ("disturbance", disturbances)):
            stages[stage], kinds[stage] = _kinds([spec.names for spec in specs])
        # One thread: the kernel costs ≈0.5 µs a vehicle, and waking numba's threads for it cost more than they
        # saved (measured); MuJoCo's own threads step the batch.
        rotors = first.vehicle.rotor_count
        self.rotors = rotors
        for other in self.simulations[1:]:
            if other.vehicle.rotor_count != rotors:
                raise ValueError("vehicles of one batch must have the same number of rotors")
        # A plug-in written in plain Python (NumPy) makes the whole batch run in the interpreter.
        self.compiled = all(spec.compiled for specs in (controllers, allocators, positions, attitudes, sensors, faults,
                                                         disturbances) for spec in specs)
        self.kernels = step_kernel(stages, rotors, self.compiled)
        self.step_kernel = self.kernels.step_batch

        base = LogLayout(0, first.layout.error_fields, rotors)  # the row without the allocator's state
        self.base = base
        columns = base.columns
        width = base.width
        sections = WorkLayout(width, rotors)
        scratch_at, consts_at, blocks_at = sections.scratch, sections.consts, sections.blocks
        blocks = []
        for s, c, a, p, q, m, f, d in zip(self.simulations, controllers, allocators, positions, attitudes, sensors,
                                          faults, disturbances, strict=True):
            blocks.append([c.parameters, a.parameters, p.parameters, q.parameters, f.parameters, a.state,
                           m.parameters, d.parameters, rotor_row(s), vehicle_ground_row(s)])
        row_width = blocks_at + max(sum(b.size for b in parts) for parts in blocks)
        self.work = np.zeros((n, row_width))
        self.ints = np.zeros((n, int_width(rotors)), dtype=np.int64)
        for v, (s, parts) in enumerate(zip(self.simulations, blocks, strict=True)):
            vehicle = s.vehicle
            consts = np.concatenate([vehicle.allocation_matrix.ravel(), vehicle.thrust_min, vehicle.thrust_max,
                                     [s.settings.divergence_limit]])
            self.work[v, consts_at:consts_at + consts.size] = consts
            at = blocks_at
            bounds = []
            for part in parts:
                self.work[v, at:at + part.size] = part
                bounds += [at, at + part.size]
                at += part.size
            iv = self.ints[v]
            iv[STEPS_TOTAL] = s.steps
            iv[CONTROLLER_KIND], iv[ALLOCATION_KIND] = kinds["controller"][v], kinds["allocation"][v]
            iv[POSITION_KIND], iv[ATTITUDE_KIND] = kinds["position"][v], kinds["attitude"][v]
            # bounds: controller, allocation, position, attitude, faults, state, sensors, disturbance, rotors, ground
            c0, c1, a0, a1, p0, p1, q0, q1, f0, f1, s0, s1, m0, m1, d0, d1, r0, r1, g0, g1 = bounds
            for block, start, end in ((CONTROLLER_BLOCK, c0, c1), (POSITION_BLOCK, p0, p1), (ATTITUDE_BLOCK, q0, q1),
                                      (FAULT_BLOCK, f0, f1), (ALLOCATION_BLOCK, a0, a1), (STATE_BLOCK, s0, s1)):
                iv[block:block + 2] = (start, end)
            iv[SENSOR_BLOCK:SENSOR_BLOCK + 2] = (m0, m1)
            iv[SENSOR_KIND], iv[FAULT_KIND] = kinds["sensors"][v], kinds["faults"][v]
            iv[DISTURBANCE_BLOCK:DISTURBANCE_BLOCK + 2] = (d0, d1)
            iv[ROTOR_BLOCK:ROTOR_BLOCK + 2] = (r0, r1)
            iv[GROUND_BLOCK:GROUND_BLOCK + 2] = (g0, g1)
            iv[DISTURBANCE_KIND] = -1 if isinstance(s.disturbance, NoDisturbance) else kinds["disturbance"][v]
            iv[OFFSETS] = int(s.faults.has_offsets)
            iv[DISTURBANCE_DRAWS] = s.sensors.draws
            iv[IDS:IDS + rotors] = vehicle.actuator_ids
            sensor_columns = s.layout.sensor_columns
            if sensor_columns:
                start = m0 + s.sensors.log_offset
                iv[SENSOR_LOG:SENSOR_LOG + 2] = (start, start + len(sensor_columns))
        self._initial_work = self.work.copy()
        self.state_sizes = [a.state.size for a in allocators]
        self.layouts = [LogLayout(size, base.error_fields, rotors, s.layout.sensor_columns)
                        for size, s in zip(self.state_sizes, self.simulations, strict=True)]
        # Memory stays bounded whatever the batch: CHUNK_BUDGET rows in all (a vehicle's log is the same whatever
        # its chunk size: chunks only decide when rows are handed on, and the noise is drawn in the same sequence).
        self.rows = max(1, min(first.settings.chunk_rows, CHUNK_BUDGET // n))
        self.chunk = np.zeros((n, self.rows, max(layout.width for layout in self.layouts)))
        self.layout = np.array([  # column offsets of the row, shared by every vehicle
            width, columns["time"].start, columns["position"].start, columns["reference_position"].start,
            columns["wrench_delivered"].start, columns["thrust_delivered"].start,
            columns["lyapunov_baseline"].start, columns["lyapunov"].start, columns["adaptation_norm"].start,
            base.span(STATE_FIELDS).start, base.span(REFERENCE_FIELDS).start,  # (spans: contiguous, as sensing needs)
            base.span(name for name, _ in base.error_fields).start, columns["wrench_desired"].start,
            columns["thrust_command"].start, columns["effectiveness_estimate"].start, columns["saturated"].start,
            columns["effectiveness"].start, scratch_at, consts_at,
            base.span(name for name, _ in base.error_fields).stop,
            first.model.body(VEHICLE_BODY).id, rotors, columns["rotor_speed"].start,
        ], dtype=np.int64)
        assert self.layout.size == LAYOUT_SIZE


    def _bind(self) -> None:
        """The physics: one MjData for a batch of one (a batch's per-call copies of the state rows cost ≈3 µs a
        step, a third of the physics), else a MuJoCo batch (hexarotor.engine.mjbatch). Both are bit-identical to
        mj_step. Two models step them: the vehicles' own, with contact detection off, and its twin with it on, for a
        vehicle near the floor (hexarotor.physics.ground); a MuJoCo batch is made with the twin (a plain-Python
        batch steps all its vehicles with it)."""
        first = self.simulations[0]
        self.free_model = first.model
        self.contact_model = contact_model(first.model)
        if len(self.simulations) == 1:
            self.batch = None
            self.data = mujoco.MjData(first.model)
            data = self.data
            self.qpos, self.qvel, self.ctrl = data.qpos[None], data.qvel[None], data.ctrl[None]
            self.xfrc = data.xfrc_applied[None]
            self.qfrc = data.qfrc_applied[None, :6]
            return
        self.data = None
        self.batch = MjBatch(self.contact_model, len(self.simulations), self.threads)
        self.qpos, self.qvel, self.ctrl = self.batch.bind("qpos"), self.batch.bind("qvel"), self.batch.bind("ctrl")
        self.xfrc = self.batch.bind("xfrc_applied")
        self.qfrc = self.batch.bind("qfrc_applied")[:, :6]

    def _physics_step(self, substeps: int) -> Callable[[], None]:
        """The physics of one control step from Python (a batch of one, or a plain-Python batch): `substeps` MuJoCo
        steps, the rotor stage before each after the first (the step kernel ran it before the first)."""
        if self.batch is not None:
            one = self.batch.step
        else:
            free, contact, data, ints = self.free_model, self.contact_model, self.data, self.ints

            def one() -> None:
                mujoco.mj_step(contact if ints[0, CONTACT] == 1 else free, data)

        if substeps == 1:
            return one
        rotor_substeps = self.kernels.rotor_substeps
        arguments = (self.ints, self.work, self.layout, self.qpos, self.qvel, self.ctrl, self.qfrc)

        def steps() -> None:
            one()
            for _ in range(substeps - 1):
                rotor_substeps(*arguments)
                one()

        return steps

    def _pooled_step(self, substeps: int, noise: np.ndarray, events: np.ndarray) -> Callable[..., int]:
        """step(k, t, dt, slot) of a compiled batch: control step k of every vehicle and then its physics, run by
        the generated module's step_block on the batch's threads (hexarotor.engine.mjbatch.MjBatch.applier), a
        block of BLOCK vehicles a call; returns what step_batch returns over all vehicles. (dt is the frame's:
        the control period, the same at every step.)"""
        n = len(self.simulations)
        frame = StepFrame(self.batch, self.ints, self.work, self.layout, self.chunk, noise, events, substeps,
                          self.simulations[0].control_period, BLOCK, self.free_model)
        firsts = np.arange(0, n, BLOCK, dtype=np.int32)  # each block is called with its first vehicle
        results = frame.results[: firsts.shape[0]]
        apply = self.batch.applier(firsts, self.kernels.step_block().address, frame.address,
                                   "a control step (a call a block of vehicles)")

        def step(k: int, t: float, dt: float, slot: int) -> int:
            frame.set_step(k, t, slot)
            apply()
            if results.min() < 0:  # a block's kernel raised (KERNEL_RAISED)
                raised = [f"{b * BLOCK}–{min(b * BLOCK + BLOCK, n) - 1}"
                          for b in np.flatnonzero(results == KERNEL_RAISED).tolist()]
                raise RuntimeError(
                    f"a compiled plug-in raised at control step {k} (t = {t:.6g} s) in the block(s) of vehicles "
                    f"{', '.join(raised[:5])}{', …' if len(raised) > 5 else ''} of the batch; its message stays "
                    f"on MuJoCo's thread: fly one of them alone to read it")
            return int(results.sum())

        return step

    def _reset(self) -> list[str | None]:
        if self.batch is not None:
            self.batch.reset()
        else:
            mujoco.mj_resetData(self.simulations[0].model, self.data)
        xfrc = self.xfrc
        body = self.simulations[0].model.body(VEHICLE_BODY).id
        written: dict[int, int] = {}  # the copies of a vehicle in a batch share their initial state: written once
        reexpressed: list[str | None] = []
        for v, s in enumerate(self.simulations):
            initial = s.initial
            first = written.setdefault(id(initial), v)
            if first == v:
                write_initial_state(self.qpos[v], self.qvel[v], initial.position, initial.attitude,
                                    initial.velocity, initial.angular_velocity)
                reexpressed.append(s.reexpressed_initial_attitude(np.ascontiguousarray(self.qpos[v, 3:7])))
            else:
                self.qpos[v], self.qvel[v] = self.qpos[first], self.qvel[first]
                reexpressed.append(reexpressed[first])
            xfrc[v, body] = 0.0  # the kernel writes the disturbance at every step
            self.qfrc[v] = 0.0  # the rotor stage writes its aerodynamics (and then the disturbance) there
            s.allocator.reset()
        if self.batch is not None:
            self.batch.forward()
        else:
            mujoco.mj_forward(self.simulations[0].model, self.data)
        # Every plug-in's parameter row and state as built: kernels that keep state in their rows (the allocator's
        # Θ̂, a sensor's delay ring, the wind's filters) start afresh at every run of the batch.
        self.work[:] = self._initial_work
        self.work[:, : self.base.width] = 0.0
        effectiveness = self.base.columns["effectiveness"]
        self.work[:, effectiveness] = 1.0
        self.ints[:, ACTIVE] = 1
        self.ints[:, PENDING] = 0
        self.ints[:, STEPS_DONE] = 0
        self.ints[:, MASK] = 0
        self.ints[:, SINGULAR] = 0
        self.ints[:, ISOLATED] = 0
        self.ints[:, DROPPED] = 0
        self.ints[:, CONTACT] = 0
        return reexpressed

    def run(self, sinks: Sequence[Sequence] = (), progress: Callable[[float], None] | None = None) -> list:
        """Fly every vehicle to its end (or divergence, or a stop signal), streaming each one's log to its sinks.
        Returns one RunResult per vehicle, in order."""
        return self._fly(sinks, progress)

    def _fly(self, sinks: Sequence[Sequence], progress: Callable[[float], None] | None) -> list:
        simulations = self.simulations
        n = len(simulations)
        sinks = list(sinks) or [()] * n
        self._bind()
        reexpressed_initial = self._reset()  # per vehicle: why its initial attitude reads back otherwise, or None
        for v in range(n):
            for sink in sinks[v]:
                attach = getattr(sink, "attach", None)
                if attach is not None:  # a sink that reads MuJoCo's own data at each chunk (tests do; in a
                    # batch of several, the state fields only: MuJoCo's threads keep no derived field per vehicle)
                    attach(self.batch if self.batch is not None else _DataView(self.data), v)
        dt = simulations[0].control_period
        rows = self.rows
        substeps = simulations[0].substeps
        # Every vehicle's metrics accumulate in rows of shared arrays, a whole batch of chunks in one kernel call.
        # (the final window's ring needs no more rows than the longest run logs: it then never wraps, as it would not)
        window = min(final_window(simulations[0].settings.control_rate), max(s.steps for s in simulations))
        metric_sums, metric_final = np.zeros((n, sums_size(self.rotors))), np.zeros((n, window))
        metrics = [MetricsAccumulator(s.settings.control_rate, s.faults.first_start, metric_sums[v], metric_final[v])
                   for v, s in enumerate(simulations)]
        fault_starts = np.array([m.fault_start_or_inf for m in metrics])
        metric_at = metric_columns(self.base)
        flush_rows = np.zeros(n, dtype=np.int64)
        records = [EventRecord() for _ in range(n)]
        views = []
        for v in range(n):
            views.append(LogChunk(self.layouts[v], rows, self.chunk[v, :, : self.layouts[v].width]))
        chunks_sent = [0] * n
        # The metrics of a flush: on MuJoCo's threads during a compiled batch's flight, else (and at the last flush)
        # on this thread.
        accumulate_here = functools.partial(accumulate_batch, self.chunk, flush_rows, metric_at, fault_starts,
                                            metric_sums, metric_final)
        accumulate = accumulate_here

        def emit(v: int, t: float, kind: str, message: str) -> None:
            event = Event(round(t, 9), kind, message)
            records[v].add(event)
            for sink in sinks[v]:
                sink.event(event)

        def flush(*vehicles: int) -> None:
            """Hand the rows logged since the last flush of each vehicle to its metrics and sinks."""
            flush_rows[:] = 0
            for v in vehicles:
                flush_rows[v] = max(0, int(self.ints[v, STEPS_DONE]) - chunks_sent[v] * rows)
            accumulate()
            for v in vehicles:
                count = int(flush_rows[v])
                if count == 0:
                    continue
                view = views[v]
                view.rows, view.index = count, chunks_sent[v]
                try:
                    for sink in sinks[v]:
                        sink.add(view)
                finally:  # a sink that raises must not be handed the same rows again
                    chunks_sent[v] += 1

        pending_faults = [sorted([*s.faults.events(), *(s.sensors.events() if hasattr(s.sensors, "events") else ())],
                                 key=lambda event: event[0]) for s in simulations]  # (sensor faults: their own)
        next_fault = min((p[0][0] for p in pending_faults if p), default=math.inf)
        generators = [np.random.default_rng(s.settings.seed) for s in simulations]
        draws = [s.sensors.draws + s.disturbance.draws for s in simulations]
        noisy = [v for v in range(n) if draws[v]]
        noise = np.zeros((n, rows, max(STATE_SIZE, *draws)))  # zeros for a vehicle without draws
        events = np.zeros((n, event_capacity(self.rotors), 5))
        statuses = ["completed"] * n
        for v, s in enumerate(simulations):
            emit(v, 0.0, "run_start", f"{s.name} with {s.allocator.name} allocation: {s.steps} control steps of "
                                      f"{dt * 1e3:g} ms, {substeps} physics step(s) each")
            if reexpressed_initial[v]:
                emit(v, 0.0, "euler_reexpressed", reexpressed_initial[v])

        # A compiled batch steps on MuJoCo's threads: one call a control step runs, per block of vehicles, the step
        # kernel and then those vehicles' physics. A batch of one and a plain-Python batch step from here. (Set up,
        # and its kernel compiled, before MuJoCo's warning handler is taken over.)
        ints, work, layout, chunk = self.ints, self.work, self.layout, self.chunk
        qpos, qvel, ctrl, xfrc, qfrc = self.qpos, self.qvel, self.ctrl, self.xfrc, self.qfrc
        pooled = self.batch is not None and self.compiled
        if pooled:
            step = self._pooled_step(substeps, noise, events)
            accumulate = PooledAccumulation(self.batch, BLOCK, chunk, flush_rows, metric_at, fault_starts,
                                            metric_sums, metric_final)
        else:
            kernel = self.step_kernel

            def step(k: int, t: float, dt: float, slot: int) -> int:
                return kernel(k, t, dt, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc, chunk, slot, noise, events)

        stop = STOP
        stopped = [False] * n
        warnings: list[str] = []
        previous_warning = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(warnings.append)
        max_steps = max(s.steps for s in simulations)
        report_every = max(1, max_steps // 20)
        physics_step = self._physics_step(substeps)
        fast = self.kernels.run_steps if (self.batch is None and codegen.FAST_SINGLE and self.compiled) else None
        model_address = self.free_model._address if fast else 0
        contact_address = self.contact_model._address if fast else 0
        data_address = self.data._address if fast else 0
        every = report_every if progress is not None else 1 << 62
        ran = None

        def report_warnings(t: float, vehicles: list[int]) -> None:
            """MuJoCo's warnings of the last physics step (the first three) as events of `vehicles`."""
            for message in warnings[:3]:
                for v in vehicles:
                    emit(v, t, "mujoco_warning", message)
            warnings.clear()

        wall_start = time.perf_counter()
        stop.install()
        stop.finishing = False
        k = 0
        try:
            while True:
                t = k * dt
                if ran is None:
                    if stop.signum is not None and k < max_steps:
                        for v in range(n):
                            if ints[v, ACTIVE] and k < ints[v, STEPS_TOTAL]:
                                ints[v, STEPS_TOTAL] = k  # complete the pending row, then stop
                                statuses[v], stopped[v] = stop.status, True
                                emit(v, t, stop.status, stop.reason)
                    slot = k % rows
                    if slot == 0:
                        for v in noisy:
                            noise[v, :, : draws[v]] = generators[v].standard_normal((rows, draws[v]))
                    result = step(k, t, dt, slot)
                else:  # numba flew up to this step and ran its kernel
                    result, ran = ran, None
                produced, active = divmod(result, ACTIVE_BASE)
                if produced or t >= next_fault - 1e-12:
                    next_fault = self._events(k, t, events, pending_faults, emit, statuses, flush, next_fault)
                if k > 0 and (k - 1) % rows == rows - 1:
                    flush(*[v for v in range(n) if ints[v, STEPS_DONE] == k])
                if progress is not None and k and k % report_every == 0:
                    progress(k / max_steps)
                if k >= max_steps or not active:
                    break
                if not pooled:
                    physics_step()
                if warnings:
                    report_warnings(t, [v for v in range(n) if ints[v, ACTIVE]])
                k += 1
                if fast is not None and stop.signum is None:
                    k, result = fast(k, max_steps, dt, next_fault, every, POLL_STEPS, substeps, model_address,
                                     contact_address, data_address, ints, work, layout, qpos, qvel, ctrl, xfrc, qfrc,
                                     chunk, noise, events)
                    if warnings:  # raised by a step inside numba: at the last physics step's time
                        report_warnings((k - 1) * dt, [0])
                    if result >= 0:
                        ran = result
        except KeyboardInterrupt:  # (raised between calls: no thread of MuJoCo's writes the rows read here)
            for v in range(n):
                if ints[v, ACTIVE] and not stopped[v]:
                    statuses[v] = stop.status
                    emit(v, int(ints[v, STEPS_DONE]) * dt, stop.status, stop.reason)
        finally:
            accumulate = accumulate_here
            stop.finishing = True
            stop.uninstall()
            mujoco.set_mju_user_warning(previous_warning)
            flush(*range(n))
        wall_time = time.perf_counter() - wall_start
        results = []
        for v in range(n):
            done = int(ints[v, STEPS_DONE])
            result_metrics = metrics[v].result()
            post_fault = result_metrics.post_fault_position_rms_m
            if done:
                headline = (f"position RMS {result_metrics.position_rms_m:.4g} m, "
                            + (f"post-fault RMS {post_fault:.4g} m, " if post_fault is not None else "")
                            + (f"last {FINAL_WINDOW:g} s RMS {result_metrics.final_position_rms_m:.4g} m"
                               if done * dt >= FINAL_WINDOW - 1e-9 else f"flown {done * dt:.3g} s"))
            else:
                headline = "no control step was logged"
            emit(v, done * dt, "run_end", f"{statuses[v]} after {done * dt:.3f} s: {headline}")
            crash = crash_record(self.ground(v), done * dt) if statuses[v] == "crashed" else None
            results.append(RunResult(statuses[v], done, done * dt, wall_time, tuple(records[v].kept),
                                     result_metrics, dict(records[v].omitted), crash))
        return results

    def ground(self, v: int) -> np.ndarray:
        """Vehicle v's ground-stage row (hexarotor.physics.ground), as the kernel left it."""
        start, end = self.ints[v, GROUND_BLOCK], self.ints[v, GROUND_BLOCK + 1]
        return self.work[v, start:end]

    def _ground_event(self, v: int, happened: int, when: float, emit, statuses: list, flush) -> bool:
        """Turn the ground stage's report for vehicle v into an event; True when the vehicle crashed (it stopped
        before its control step)."""
        row = self.ground(v)
        tilt = math.degrees(row[ground_stage.G_TILT])
        if happened == ground_stage.GE_CRASHED:
            emit(v, when, "crashed", crash_message(row))
            statuses[v] = "crashed"
            flush(v)
            return True
        if happened == ground_stage.GE_TOUCHDOWN:
            emit(v, when, "touchdown", f"at {row[ground_stage.G_IMPACT_SPEED]:.3f} m/s into the floor, tilt "
                                       f"{tilt:.1f}° (the gear survives {row[ground_stage.G_SPEED_MAX]:g} m/s)")
        elif happened == ground_stage.GE_LIFTOFF:
            emit(v, when, "liftoff", "the gear left the floor")
        elif happened == ground_stage.GE_LANDED:
            delay = row[ground_stage.G_DISARM_DELAY]
            emit(v, when, "landed", "on its gear and still for "
                                    f"{ground_stage.LAND_TIME:g} s" + (f"; the motors are cut in {delay:g} s"
                                                                       if math.isfinite(delay) else ""))
        elif happened == ground_stage.GE_DISARMED:
            emit(v, when, "disarmed", "the motors are cut (they coast down) for the rest of the flight")
        return False

    def _events(self, k, t, events, pending_faults, emit, statuses, flush, next_fault: float) -> float:
        """Turn the kernel's event rows of step k into events, with the scheduled fault events of time t between
        a vehicle's sensing events and its saturation events (the order of the single-vehicle loop). Returns the
        time of the next scheduled fault event (`next_fault` before this step's)."""
        dt = self.simulations[0].control_period
        ints = self.ints
        faults_due = t >= next_fault - 1e-12
        # Before the next fault's time only vehicles with kernel events have anything to report.
        vehicles = range(len(self.simulations)) if faults_due else np.flatnonzero(
            ints[:, EVENTS] + ints[:, DROPPED]).tolist()
        for v in vehicles:
            dropped = int(ints[v, DROPPED])
            if dropped:
                emit(v, k * dt, "events_dropped", f"{dropped} kernel event(s) did not fit the event rows of step {k} "
                                                  f"(capacity {events.shape[1]}); the log itself is complete")
                ints[v, DROPPED] = 0
            rows = events[v, : ints[v, EVENTS]].tolist()
            late = [row for row in rows if row[2] >= EV_SATURATION]
            stopped_before_control = False
            for row in rows:
                if row[2] >= EV_SATURATION:
                    continue
                code, when = int(row[2]), int(row[1]) * dt
                if code == EV_DIVERGED_ERROR:
                    limit = self.simulations[v].settings.divergence_limit
                    emit(v, when, "diverged", f"position error {row[4]:.6g} m exceeds the limit of {limit:g} m")
                    statuses[v] = "diverged"
                    stopped_before_control = True
                    flush(v)
                elif code == EV_DIVERGED_STATE:
                    emit(v, when, "diverged", "state is not finite")
                    statuses[v] = "diverged"
                    stopped_before_control = True
                    flush(v)
                elif code == EV_BATTERY_EMPTY:
                    emit(v, when, "battery_empty", "all of the battery's energy is drawn: the ESCs cut the motors "
                                                   "(they coast down)")
                elif EV_GROUND < code <= EV_GROUND + ground_stage.GE_CRASHED:
                    stopped_before_control |= self._ground_event(v, code - EV_GROUND, when, emit, statuses, flush)
                elif code == EV_SINGULAR:
                    emit(v, when, "euler_singularity",
                         f"pitch {math.degrees(row[4]):.3f} deg: |cos θ| < {SINGULARITY_COS_THETA:g}")
                elif code == EV_SINGULAR_END:
                    emit(v, when, "euler_singularity_end", f"pitch {math.degrees(row[4]):.3f} deg")
            # (a vehicle that diverged or crashed at an earlier step has no faults to come: it flies no more)
            controlled = (statuses[v] not in ("diverged", "crashed") and not stopped_before_control
                          and k < ints[v, STEPS_TOTAL])
            pending = pending_faults[v]
            while controlled and pending and t >= pending[0][0] - 1e-12:
                emit(v, *pending.pop(0))
            for row in late:
                code, when, rotor = int(row[2]), int(row[1]) * dt, int(row[3])
                if code == EV_DIVERGED_THRUST:
                    emit(v, when, "diverged", "thrust command is not finite (or beyond 1e9 N)")
                    statuses[v] = "diverged"
                    flush(v)
                elif code == EV_ISOLATED:
                    name = self.simulations[v].allocator.name
                    emit(v, when, "rotor_isolated", f"rotor {rotor + 1}: declared failed by the {name} allocation, "
                                                    "which flies without it")
                else:
                    kind = "saturation_start" if code == EV_SATURATION else "saturation_end"
                    emit(v, when, kind, f"rotor {rotor + 1}: command {fixed(row[4], '.3f')} N")
        if not faults_due:
            return next_fault
        return min((p[0][0] for p in pending_faults if p), default=math.inf)
