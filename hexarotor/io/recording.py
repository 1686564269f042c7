"""Rerun recordings: every run streamed chunk by chunk from the log while it goes, with a stored blueprint.

Entity layout (users query recordings by these paths; all time-varying data is on the `sim_time` timeline):

    /scenario                            TextDocument: the scenario file's text (static)
    /flight_order                        TextDocument: the runs' names in the order flown, a JSON list (static)
    /world/floor, /world/axes            the floor grid and world axes (static)
    /world/reference_path                LineStrips3D: the whole reference path (static)
    /runs/<allocation>/vehicle           Transform3D: the vehicle's pose (decimated to ≈50 Hz)
    /runs/<allocation>/vehicle/geometry/<geom>   hub, arms, propellers from the model's own geoms (static)
    /runs/<allocation>/vehicle/thrust    Arrows3D: one per rotor, length ∝ delivered thrust, green → red as the
                                         effectiveness falls to 0 (≈50 Hz, body frame)
    /runs/<allocation>/flown_path/<k>    LineStrips3D: the flown path, one strip per log chunk (≈50 Hz points)
    /runs/<allocation>/plots/<name>      Scalars, one row per control step (see `plots` for names and series)
    /runs/<allocation>/onboard/<name>    Scalars of the onboard suite (see `onboard_plots`): each sensor's readings
                                         at the steps it released one, the filter's estimate beside the truth,
                                         its errors and 1σ, its biases
    /runs/<allocation>/events            TextLog: run start/end, faults, saturation, singularity, divergence
    /runs/<allocation>/summary           TextDocument: the JSON summary (static, written when the run ends)
"""

import shutil
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from hexarotor.controllers.kinematics import wrap_angle
from hexarotor.engine.events import Event
from hexarotor.engine.log import LogChunk
from hexarotor.errors import RecordingError
from hexarotor.io.json_text import json_text
from hexarotor.io.recording_reader import FLIGHT_ORDER
from hexarotor.physics.state import quaternion_from_euler
from hexarotor.scenario.parse import Scenario
from hexarotor.vehicle import read_vehicle, rotor_frames
from hexarotor.vehicle.model import VEHICLE_BODY

TIMELINE = "sim_time"
POSE_RATE = 50.0  # Hz: the 3D stream's rate (time series keep the control rate)
THRUST_ARROW_SCALE = 0.05  # m per N
REFERENCE_PATH_POINTS = 20_000
XYZ = ["x", "y", "z"]
WRENCH = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]


def sim_time(seconds: np.ndarray | float) -> np.ndarray:
    """Times (s) as exact nanosecond durations (Rerun truncates float seconds: 1.029 s → 1.028999999 s)."""
    return np.round(np.asarray(seconds) * 1e9).astype("timedelta64[ns]")


@dataclass(frozen=True)
class Plot:
    """A vector time-series entity: its values per chunk (rows × len(series)) and series names. A `sampled` plot
    (a sensor's readings) sends the rows where its first value is finite, all of them (the plot rate does not thin
    a sensor's own rate); `group` is the subtree it lives in under its run."""

    name: str
    series: tuple[str, ...]
    values: Callable[[LogChunk], np.ndarray]
    sampled: bool = False
    group: str = "plots"


def plots(rotors: int = 6, speeds: bool = False) -> tuple[Plot, ...]:
    """The time-series entities of a vehicle with N rotors (one series per rotor where the quantity is per rotor),
    with `rotor_speed` (rad/s) when the vehicle has rotor-speed motors. Each entity costs ≈0.3 µs per row to send
    whatever its width, so related signals share one entity."""
    names = [f"rotor_{i}" for i in range(1, rotors + 1)]
    speed = (Plot("rotor_speed", tuple(f"{r}_rad_s" for r in names), lambda c: c.rotor_speed),) if speeds else ()
    return (*speed,
        Plot("position", (*XYZ, "x_ref", "y_ref", "z_ref"), lambda c: np.hstack([c.position, c.reference_position])),
        Plot("velocity", ("vx", "vy", "vz", "vx_ref", "vy_ref", "vz_ref"),
             lambda c: np.hstack([c.velocity, c.reference_velocity])),
        Plot("attitude_deg", ("roll", "pitch", "yaw", "roll_ref", "pitch_ref", "yaw_ref"),
             lambda c: np.degrees(np.hstack([c.attitude, c.reference_attitude]))),
        Plot("angular_velocity", ("p", "q", "r"), lambda c: c.angular_velocity),
        Plot("position_error", ("position_error_m",),
             lambda c: np.linalg.norm(c.reference_position - c.position, axis=1)[:, None]),
        Plot("attitude_error", ("attitude_error_deg",),
             lambda c: np.degrees(np.linalg.norm(wrap_angle(c.reference_attitude - c.attitude), axis=1))[:, None]),
        Plot("wrench", tuple(f"{w}_desired" for w in WRENCH) + tuple(f"{w}_delivered" for w in WRENCH),
             lambda c: np.hstack([c.wrench_desired, c.wrench_delivered])),
        Plot("thrust", tuple(f"{r}_command" for r in names) + tuple(f"{r}_delivered" for r in names),
             lambda c: np.hstack([c.thrust_command, c.thrust_delivered])),
        Plot("effectiveness", tuple(f"{r}_true" for r in names) + tuple(f"{r}_estimate" for r in names),
             lambda c: np.hstack([c.effectiveness, c.effectiveness_estimate])),
        Plot("adaptation_norm", ("theta_hat_norm",), lambda c: c.adaptation_norm[:, None]),
        Plot("lyapunov", ("V0", "V"), lambda c: np.column_stack([c.lyapunov_baseline, c.lyapunov])),
        Plot("saturated", tuple(f"{r}_saturated" for r in names), lambda c: c.saturated),
    )


#: The entities of the six-rotor vehicles.
PLOTS = plots(6)

#: The onboard suite's readings: (the log's first column, entity, series, degrees?) per sensor quantity.
READINGS = (
    ("imu_gyro_x", "imu_gyro", ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"), False),
    ("imu_accel_x", "imu_accel", ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"), False),
    ("gnss_x", "gnss_position", XYZ, False),
    ("gnss_vx", "gnss_velocity", ("vx", "vy", "vz"), False),
    ("mocap_x", "mocap_position", XYZ, False),
    ("mocap_roll", "mocap_attitude_deg", ("roll", "pitch", "yaw"), True),
    ("barometer_altitude", "barometer", ("altitude_m",), False),
    ("magnetometer_x", "magnetometer", ("x_gauss", "y_gauss", "z_gauss"), False),
)
#: The filter's estimated quantities: (its first estimate column, entity stem, series, truth field, degrees?).
ESTIMATES = (
    ("x", "position", XYZ, "position", False),
    ("vx", "velocity", ("vx", "vy", "vz"), "velocity", False),
    ("roll", "attitude", ("roll", "pitch", "yaw"), "attitude", True),
)


def _columns(first: str, width: int) -> Callable[[LogChunk], np.ndarray]:
    """The `width` consecutive log columns from `first` (the onboard suite writes a quantity's axes together)."""

    def values(chunk: LogChunk) -> np.ndarray:
        start = chunk.layout.columns[first].start
        return chunk.data[: chunk.rows, start:start + width]

    return values


def onboard_plots(sensor_columns: Sequence[str]) -> tuple[Plot, ...]:
    """The entities of an onboard suite's log columns (hexarotor.sensing.onboard): each present sensor's readings
    (sampled: the steps it released one), and with the filter its estimate beside the truth, its error beside its
    own 1σ (attitude in degrees, the error wrapped) and its bias estimates with their 1σ."""
    present = set(sensor_columns)
    found = []
    for first, name, series, degrees in READINGS:
        if first in present:
            raw = _columns(first, len(series))
            found.append(Plot(name, tuple(series), (lambda c, raw=raw: np.degrees(raw(c))) if degrees else raw,
                              sampled=True, group="onboard"))
    speeds = sorted((c for c in present if c.startswith("rotor_speed_measured_")), key=lambda c: int(c.rsplit("_")[-1]))
    if speeds:
        found.append(Plot("rotor_speed_measured", tuple(f"rotor_{c.rsplit('_')[-1]}_rad_s" for c in speeds),
                          _columns(speeds[0], len(speeds)), sampled=True, group="onboard"))
    if "estimate_x" not in present:
        return tuple(found)
    for first, stem, series, truth, degrees in ESTIMATES:
        estimate, std = _columns(f"estimate_{first}", 3), _columns(f"estimate_std_{first}", 3)

        def both(c: LogChunk, estimate=estimate, truth=truth, degrees=degrees) -> np.ndarray:
            values = np.hstack([estimate(c), c.column(truth)])
            return np.degrees(values) if degrees else values

        def error(c: LogChunk, estimate=estimate, std=std, truth=truth, degrees=degrees) -> np.ndarray:
            difference = estimate(c) - c.column(truth)
            values = np.hstack([wrap_angle(difference) if degrees else difference, std(c)])
            return np.degrees(values) if degrees else values

        unit = "_deg" if degrees else ""
        found.append(Plot(f"estimate_{stem}{unit}",
                          (*(f"{a}_estimate" for a in series), *(f"{a}_true" for a in series)), both, group="onboard"))
        found.append(Plot(f"estimate_{stem}_error{unit}", (*(f"{a}_error" for a in series),
                                                            *(f"{a}_std" for a in series)), error, group="onboard"))
    for sensor, unit in (("gyroscope", "rad_s"), ("accelerometer", "m_s2")):
        bias, std = _columns(f"estimate_{sensor}_bias_x", 3), _columns(f"estimate_std_{sensor}_bias_x", 3)
        found.append(Plot(f"estimate_{sensor}_bias", (*(f"{a}_{unit}" for a in "xyz"), *(f"{a}_std" for a in "xyz")),
                          lambda c, bias=bias, std=std: np.hstack([bias(c), std(c)]), group="onboard"))
    return tuple(found)

RUN_COLORS = {"nominal": (230, 80, 60), "adaptive": (60, 140, 230), "oracle": (70, 190, 90)}
EVENT_LEVELS = {
    "diverged": rr.TextLogLevel.ERROR, "error": rr.TextLogLevel.ERROR, "interrupted": rr.TextLogLevel.WARN,
    "terminated": rr.TextLogLevel.WARN,
    "euler_singularity": rr.TextLogLevel.WARN, "euler_reexpressed": rr.TextLogLevel.WARN,
    "saturation_start": rr.TextLogLevel.WARN, "fault_start": rr.TextLogLevel.WARN,
}


def run_root(allocation: str) -> str:
    """The entity subtree of one run."""
    return f"/runs/{allocation}"


def quaternion_xyzw(attitude: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (n × 3, rad) → unit quaternions (n × 4) in Rerun's x, y, z, w order (MuJoCo's is w first)."""
    return np.roll(quaternion_from_euler(attitude), -1, axis=-1)


def blueprint(allocations: Sequence[str], sensor_columns: Sequence[str] = ()) -> rrb.Blueprint:
    """3D view left; position, error, thrust and effectiveness right; events below; time panel on sim_time
    (following the newest data). With several runs, each panel overlays all of them. With an onboard suite
    (`sensor_columns`, its log columns) a second tab shows the IMU, and the filter's estimate and errors."""
    roots = [run_root(a) for a in allocations]
    crowded = rrb.PlotLegend(visible=len(roots) == 1)

    def plots(name: str, group: str = "plots") -> list[str]:
        return [f"{root}/{group}/{name}" for root in roots]

    world = ["/world/**"] + [f"{root}/{part}/**" for root in roots for part in ("vehicle", "flown_path")]
    eye = rrb.EyeControls3D(position=(3.2, -3.2, 2.6), look_target=(0.0, 0.0, 0.6), eye_up=(0.0, 0.0, 1.0))
    flight = rrb.Vertical(
        rrb.Horizontal(
            rrb.Spatial3DView(name="vehicle", origin="/", contents=world, eye_controls=eye),
            rrb.Vertical(
                rrb.TimeSeriesView(name="position and reference [m]", contents=plots("position"),
                                   plot_legend=crowded),
                rrb.TimeSeriesView(name="position error [m]", contents=plots("position_error"),
                                   plot_legend=rrb.PlotLegend(corner="RightTop")),
                rrb.TimeSeriesView(name="rotor thrust, commanded and delivered [N]", contents=plots("thrust"),
                                   plot_legend=crowded),
                rrb.TimeSeriesView(name="effectiveness, true and estimated", contents=plots("effectiveness"),
                                   plot_legend=crowded),
            ),
            column_shares=[3, 2],
        ),
        rrb.TextLogView(name="events", contents=[f"{root}/events" for root in roots]),
        row_shares=[4, 1],
        name="flight",
    )
    onboard = {p.name: p for p in onboard_plots(sensor_columns)}
    views = [rrb.TimeSeriesView(name=title, contents=plots(name, "onboard"), plot_legend=crowded)
             for name, title in (("imu_gyro", "gyroscope [rad/s, IMU frame]"),
                                 ("imu_accel", "accelerometer, specific force [m/s², IMU frame]"),
                                 ("estimate_position", "position, estimated and true [m]"),
                                 ("estimate_position_error", "position estimate's error and its 1σ [m]"),
                                 ("estimate_attitude_error_deg", "attitude estimate's error and its 1σ [deg]"))
             if name in onboard]
    layout = rrb.Tabs(flight, rrb.Grid(*views, name="onboard")) if views else flight
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, play_state="following", state="collapsed"),
    )


def viewer_executable() -> str | None:
    """The `rerun` viewer installed beside this Python (a virtual environment's bin/ need not be on PATH)."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


class Recording:
    """One Rerun recording (a file, a spawned viewer or a gRPC address) holding one or more runs.

    Use as a context manager: the stream is closed (the file gets its footer) on every exit path.
    """

    def __init__(self, scenario: Scenario, allocations: Sequence[str], *, path: Path | None = None,
                 spawn: bool = False, connect: str | None = None, plot_rate: float | None = None) -> None:
        """`plot_rate` (Hz): the rate of the time-series plots (every k-th control step, k = round(control rate /
        plot_rate)); None: every control step. The 3D stream keeps ≈POSE_RATE, events are all kept."""
        self.allocations = tuple(allocations)
        if plot_rate is not None and not plot_rate > 0.0:
            raise ValueError(f"plot_rate must be positive (Hz) or None, got {plot_rate!r}")
        self.plot_rate = plot_rate
        self.stream = rr.RecordingStream("hexarotor", recording_id=f"{scenario.name}-{'-'.join(allocations)}")
        default = blueprint(self.allocations, tuple(getattr(scenario.sensors, "log_columns", ())))
        if path is not None:
            self.stream.save(path, default_blueprint=default)
        elif spawn:
            try:
                rr.spawn(executable_path=viewer_executable(), default_blueprint=default, recording=self.stream)
            except RuntimeError as error:
                raise RecordingError(f"--spawn: cannot start the Rerun viewer ({str(error).splitlines()[0]})") from None
        elif connect is not None:
            try:
                self.stream.connect_grpc(connect, default_blueprint=default)
            except (RuntimeError, ValueError) as error:
                raise RecordingError(f"--connect: {connect}: {str(error).splitlines()[0]}") from None
        else:
            raise ValueError("a recording needs a path, spawn=True or a connect address")
        self.path = path
        self.destination = str(path) if path is not None else ("the spawned viewer" if spawn else connect)
        self._closed = False
        self.stream.log("/scenario", rr.TextDocument(scenario.text or scenario.name, media_type="text/plain"),
                        static=True)
        # the runs in the order flown (a reader meets the entities in the order chunks were written)
        self.stream.log(FLIGHT_ORDER, rr.TextDocument(json_text(list(self.allocations)), media_type="text/plain"),
                        static=True)
        self._static_world(scenario)

    def _static_world(self, scenario: Scenario) -> None:
        log = self.stream.log
        ticks = np.arange(-5.0, 5.01, 0.5)
        lines = [[(x, -5.0, 0.0), (x, 5.0, 0.0)] for x in ticks] + [[(-5.0, y, 0.0), (5.0, y, 0.0)] for y in ticks]
        log("/world/floor", rr.LineStrips3D(lines, colors=(90, 90, 100), radii=0.003), static=True)
        log("/world/axes", rr.Arrows3D(vectors=np.eye(3) * 0.5, colors=[(230, 60, 60), (60, 200, 60), (60, 90, 230)]),
            static=True)
        count = int(min(REFERENCE_PATH_POINTS, max(2, scenario.duration * POSE_RATE + 1)))
        points = np.empty((count, 3))
        value = np.empty(9)
        for i, t in enumerate(np.linspace(0.0, scenario.duration, count)):
            scenario.position_reference.evaluate(float(t), value)
            points[i] = value[:3]
        log("/world/reference_path", rr.LineStrips3D([points], colors=(200, 200, 200), radii=0.004), static=True)

    def run(self, allocation: str, model: mujoco.MjModel, control_rate: float,
            sensor_columns: Sequence[str] = ()) -> "RunRecorder":
        """The log sink that records one run into its subtree (`sensor_columns`: its log's onboard columns,
        `Simulation.layout.sensor_columns`)."""
        return RunRecorder(self, allocation, model, control_rate, sensor_columns)

    def close(self) -> None:
        """Flush and close the stream (idempotent). Raises RecordingError if a viewer could not be reached."""
        if self._closed:
            return
        self._closed = True
        try:
            self.stream.flush(timeout_sec=30.0)
        except RuntimeError as error:
            raise RecordingError(f"the recording could not be delivered to {self.destination}: "
                                 f"{str(error).splitlines()[0]}") from None
        finally:
            self.stream.disconnect()

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, kind, error, traceback) -> None:
        self.close()


class RunRecorder:
    """A LogSink streaming one run: time series at the control rate, 3D at ≈POSE_RATE, events as text."""

    def __init__(self, recording: Recording, allocation: str, model: mujoco.MjModel, control_rate: float,
                 sensor_columns: Sequence[str] = ()) -> None:
        self.stream = recording.stream
        self.root = run_root(allocation)
        self.label = allocation if len(recording.allocations) > 1 else ""
        self.color = RUN_COLORS.get(allocation, (200, 200, 60))
        self.stride = max(1, round(control_rate / POSE_RATE))
        rate = recording.plot_rate
        self.plot_stride = 1 if rate is None else max(1, round(control_rate / rate))
        self._rows_seen = 0
        self._last_point: np.ndarray | None = None
        self._last_time = 0.0
        self._rotor_positions, self._rotor_axes = rotor_frames(model)
        self.plots = (*plots(len(self._rotor_positions), bool(read_vehicle(model).rotor_physics.speed_rotors.any())),
                      *onboard_plots(sensor_columns))
        self._static(model)

    def _static(self, model: mujoco.MjModel) -> None:
        log = self.stream.log
        body = model.body(VEHICLE_BODY).id
        for geom_id in range(model.ngeom):
            if model.geom_bodyid[geom_id] != body:
                continue
            geom = model.geom(geom_id)
            quat = np.roll(geom.quat, -1)  # w, x, y, z → x, y, z, w
            rgba = (np.asarray(geom.rgba) * 255).astype(np.uint8)
            if self.label and geom.name == "hub":
                rgba = np.array([*self.color, 255], dtype=np.uint8)
            path = f"{self.root}/vehicle/geometry/{geom.name or geom_id}"
            kind = geom.type[0]
            if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                archetype = rr.Cylinders3D(lengths=[2 * geom.size[1]], radii=[geom.size[0]], centers=[geom.pos],
                                           quaternions=[quat], colors=[rgba])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                # Rerun's capsule starts at its translation and extends along +z; MuJoCo's is centred.
                start = geom.pos - np.array(_rotate(geom.quat, np.array([0.0, 0.0, geom.size[1]])))
                archetype = rr.Capsules3D(lengths=[2 * geom.size[1]], radii=[geom.size[0]], translations=[start],
                                          quaternions=[quat], colors=[rgba])
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                archetype = rr.Boxes3D(half_sizes=[geom.size], centers=[geom.pos], quaternions=[quat], colors=[rgba])
            else:
                continue
            log(path, archetype, static=True)
        for plot in self.plots:
            names = [f"{self.label}: {s}" if self.label else s for s in plot.series]
            log(f"{self.root}/{plot.group}/{plot.name}", rr.SeriesLines(names=names), static=True)

    def add(self, chunk: LogChunk) -> None:
        """Stream one chunk (all of it; the 3D part decimated)."""
        rows = chunk.rows
        if rows == 0:
            return
        send = self.stream.send_columns
        # every plot_stride-th control step of the run, across chunks (a slice: a view, no copy at full rate)
        kept = slice((-self._rows_seen) % self.plot_stride, rows, self.plot_stride)
        times = rr.TimeColumn(TIMELINE, duration=sim_time(chunk.time[kept]))
        for plot in self.plots:
            if plot.sampled:  # the steps where the sensor released a reading (NaN elsewhere), at its own rate
                values = plot.values(chunk)
                released = np.isfinite(values[:, 0])
                if released.any():
                    send(f"{self.root}/{plot.group}/{plot.name}",
                         indexes=[rr.TimeColumn(TIMELINE, duration=sim_time(chunk.time[released]))],
                         columns=rr.Scalars.columns(scalars=np.ascontiguousarray(values[released],
                                                                                  dtype=np.float64)))
            elif len(range(rows)[kept]):
                values = np.ascontiguousarray(plot.values(chunk)[kept], dtype=np.float64)
                send(f"{self.root}/{plot.group}/{plot.name}", indexes=[times],
                     columns=rr.Scalars.columns(scalars=values))
        first = (-self._rows_seen) % self.stride
        picked = np.arange(first, rows, self.stride)
        self._rows_seen += rows
        if picked.size == 0:
            return
        pose_times = rr.TimeColumn(TIMELINE, duration=sim_time(chunk.time[picked]))
        position = chunk.position[picked]
        send(f"{self.root}/vehicle", indexes=[pose_times],
             columns=rr.Transform3D.columns(translation=position, quaternion=quaternion_xyzw(chunk.attitude[picked])))
        thrust = chunk.thrust_delivered[picked]  # n × N
        rotors = thrust.shape[1]
        vectors = (thrust[:, :, None] * THRUST_ARROW_SCALE * self._rotor_axes[None]).reshape(-1, 3)
        origins = np.broadcast_to(self._rotor_positions, (picked.size, rotors, 3)).reshape(-1, 3)
        health = np.clip(chunk.effectiveness[picked], 0.0, 1.0).reshape(-1, 1)
        colors = np.hstack([255 * (1 - health), 200 * health, np.full_like(health, 40), np.full_like(health, 255)])
        send(f"{self.root}/vehicle/thrust", indexes=[pose_times],
             columns=rr.Arrows3D.columns(vectors=vectors, origins=origins, colors=colors.astype(np.uint8))
             .partition(np.full(picked.size, rotors)))
        strip = position if self._last_point is None else np.vstack([self._last_point, position])
        self._last_point = position[-1].copy()
        self.stream.set_time(TIMELINE, duration=sim_time(chunk.time[picked[0]]))
        self.stream.log(f"{self.root}/flown_path/{chunk.index:06d}",
                        rr.LineStrips3D([strip], colors=self.color, radii=0.006))
        self._last_time = float(chunk.time[-1])

    def event(self, event: Event) -> None:
        """One event as a text log line at its time."""
        self.stream.set_time(TIMELINE, duration=sim_time(event.time_s))
        level = EVENT_LEVELS.get(event.kind, rr.TextLogLevel.INFO)
        self.stream.log(f"{self.root}/events", rr.TextLog(f"{event.kind}: {event.message}", level=level))

    def fail(self, error: BaseException) -> None:
        """Record that the run raised (the recording is still closed cleanly by its owner)."""
        self.event(Event(self._last_time, "error", f"{type(error).__name__}: {error}"))

    def finish(self, summary: dict) -> None:
        """Store the run's JSON summary."""
        self.stream.log(f"{self.root}/summary", rr.TextDocument(json_text(summary),
                                                                 media_type="text/plain"), static=True)


def _rotate(quat: np.ndarray, vector: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, vector, quat)
    return out
