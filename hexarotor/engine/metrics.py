"""Tracking and actuation metrics, accumulated chunk by chunk (bounded memory for any run length).

Position and attitude errors are computed from the true state and the reference (not the controller's view):
e_x = X_d − X (m), e_η = η_d − η (each Euler angle wrapped to (−π, π], reported in degrees), and the attitude
angle: the rotation angle between R and R_d, ∠(R_dᵀR) = atan2(|½(M − Mᵀ)^∨|, (tr M − 1)/2) with M = R_dᵀR, in
[0°, 180°]. The attitude angle does not depend on how the attitude is written: over a flip, or near θ = ±90°, the
Euler errors can be large for one rotation (two Euler triples name it); the angle is not. RMS values are over
control steps.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import carray, njit

from hexarotor.controllers.geometric import rotation_error
from hexarotor.controllers.kinematics import rotation_from_euler, wrap_angle
from hexarotor.engine.addresses import address_of, pointer
from hexarotor.engine.log import LogChunk
from hexarotor.engine.mjbatch import apply_function

#: Length (s) of the window `final_position_rms_m` covers: the last seconds of the run.
FINAL_WINDOW = 5.0
#: Position error (m) below which a vehicle counts as recovered (`recovery_time_s`, the campaigns' statistics).
RECOVERY_THRESHOLD = 0.05


@dataclass(frozen=True)
class Metrics:
    """Summary numbers of one run. Post-fault fields cover t ≥ the first fault's start; None without faults.
    A run stopped before its first logged step has None for every error and actuation figure."""

    position_rms_m: float | None
    position_max_m: float | None
    attitude_rms_deg: float | None
    attitude_max_deg: float | None
    post_fault_position_rms_m: float | None
    post_fault_position_max_m: float | None
    post_fault_axis_rms_m: list[float] | None
    final_position_rms_m: float | None
    max_thrust_n: float | None
    saturated_fraction: float | None
    effectiveness_true: list[float]
    effectiveness_estimate: list[float | None]
    #: From the first fault's start (t = 0 without faults) until the position error stays below RECOVERY_THRESHOLD
    #: to the end of the run (0 if it never rose above it); None if it is above at the end.
    recovery_time_s: float | None = None
    #: RMS and largest rotation angle between the attitude and the reference attitude (deg; see the module).
    attitude_angle_rms_deg: float | None = None
    attitude_angle_max_deg: float | None = None

    def to_json(self) -> dict:
        """Plain JSON-ready dict."""
        return asdict(self)


# Running sums of one run (MetricsAccumulator.sums), in this order; then the last row's Λ and Λ̂ (N each).
STEPS, POSITION_SQ, POSITION_MAX_SQ, ATTITUDE_SQ, ATTITUDE_MAX_SQ, POST_STEPS, POST_X, POST_Y, POST_Z, \
    POST_MAX_SQ, MAX_THRUST, SATURATED_STEPS, FINAL_COUNT = range(13)
LAST_ABOVE, LAST_SQ = 13, 14  # time (s) of the last row at or above the threshold from the fault on; last row's |e|²
ANGLE_SQ, ANGLE_MAX_SQ = 15, 16  # the attitude angle's running sum of squares and largest square
LAST_TRUE = 17  # the last row's Λ (N), then its Λ̂ (N)


def sums_size(rotors: int) -> int:
    """Floats of the running sums of a vehicle with N rotors."""
    return LAST_TRUE + 2 * rotors
#: Columns `_accumulate` reads, in the order of its `at` argument.
READ = ("time", "position", "reference_position", "attitude", "reference_attitude", "thrust_command", "saturated",
        "effectiveness", "effectiveness_estimate", "reference_rotation")


@njit(cache=True)
def attitude_angle(row: np.ndarray, attitude_at: int, rotation_reference_at: int, rotation: np.ndarray) -> float:
    """The rotation angle (rad, in [0, π]) between the attitude (ZYX Euler at `attitude_at`) and the reference
    rotation (9 row-major entries at `rotation_reference_at`) of one log row; `rotation` is 3×3 scratch.
    With the geometric controller's e_R and Ψ: sin = |e_R|, cos = 1 − Ψ."""
    rotation_from_euler(row[attitude_at:attitude_at + 3], rotation)
    _, e_r, psi = rotation_error(rotation, row[rotation_reference_at:rotation_reference_at + 9])
    return math.atan2(math.sqrt(e_r[0] * e_r[0] + e_r[1] * e_r[1] + e_r[2] * e_r[2]), 1.0 - psi)


@njit(cache=True)
def _accumulate(data: np.ndarray, rows: int, at: np.ndarray, fault_start: float, sums: np.ndarray,
                final: np.ndarray) -> None:
    """Add `rows` log rows to the running sums (one compiled pass: a batch flushes hundreds of chunks a second).
    `at` holds the column offsets of the READ columns; `final` is the ring buffer of squared position errors of
    the final window. Recovery is watched from `fault_start` on (from 0 when it is infinite: no fault)."""
    watch_from = fault_start if fault_start < math.inf else 0.0
    threshold_sq = RECOVERY_THRESHOLD * RECOVERY_THRESHOLD
    time_at, position_at, reference_at, attitude_at, attitude_reference_at, command_at, saturated_at = (
        at[0], at[1], at[2], at[3], at[4], at[5], at[6])
    rotation_reference_at = at[9]
    rotors = (sums.shape[0] - LAST_TRUE) // 2
    if rows == 0:
        return
    rotation = np.empty((3, 3))
    size = final.shape[0]
    count = int(sums[FINAL_COUNT])
    for i in range(rows):
        row = data[i]
        ex = row[reference_at] - row[position_at]
        ey = row[reference_at + 1] - row[position_at + 1]
        ez = row[reference_at + 2] - row[position_at + 2]
        position_sq = ex * ex + ey * ey + ez * ez
        attitude_sq = 0.0
        for j in range(3):
            e = wrap_angle(row[attitude_reference_at + j] - row[attitude_at + j])
            attitude_sq += e * e
        sums[POSITION_SQ] += position_sq
        sums[POSITION_MAX_SQ] = max(sums[POSITION_MAX_SQ], position_sq)
        sums[ATTITUDE_SQ] += attitude_sq
        sums[ATTITUDE_MAX_SQ] = max(sums[ATTITUDE_MAX_SQ], attitude_sq)
        angle = attitude_angle(row, attitude_at, rotation_reference_at, rotation)
        sums[ANGLE_SQ] += angle * angle
        sums[ANGLE_MAX_SQ] = max(sums[ANGLE_MAX_SQ], angle * angle)
        if position_sq >= threshold_sq and row[time_at] >= watch_from:
            sums[LAST_ABOVE] = row[time_at]
        if row[time_at] >= fault_start:
            sums[POST_STEPS] += 1.0
            sums[POST_X] += ex * ex
            sums[POST_Y] += ey * ey
            sums[POST_Z] += ez * ez
            sums[POST_MAX_SQ] = max(sums[POST_MAX_SQ], position_sq)
        saturated = False
        for j in range(rotors):
            sums[MAX_THRUST] = max(sums[MAX_THRUST], row[command_at + j])
            saturated = saturated or row[saturated_at + j] != 0.0
        if saturated:
            sums[SATURATED_STEPS] += 1.0
        final[count % size] = position_sq
        count += 1
    sums[STEPS] += rows
    sums[FINAL_COUNT] = count
    sums[LAST_SQ] = final[(count - 1) % size]
    for j in range(rotors):
        sums[LAST_TRUE + j] = data[rows - 1, at[7] + j]
        sums[LAST_TRUE + rotors + j] = data[rows - 1, at[8] + j]


@njit(cache=True)
def accumulate_batch(chunk: np.ndarray, rows: np.ndarray, at: np.ndarray, fault_start: np.ndarray,
                     sums: np.ndarray, final: np.ndarray) -> None:
    """`_accumulate` for every vehicle of a batch in one call: chunk (vehicles, rows, columns), rows[v] rows of
    vehicle v (0: none), sums (vehicles, sums_size(N)), final (vehicles, window)."""
    for v in range(chunk.shape[0]):
        _accumulate(chunk[v], rows[v], at, fault_start[v], sums[v], final[v])


# The frame of accumulate_block (int64 slots): the batch's arrays by address and shape.
(M_VEHICLES, M_BLOCK, M_CHUNK, M_CHUNK_ROWS, M_CHUNK_WIDTH, M_ROWS, M_AT, M_AT_SIZE, M_FAULT_START, M_SUMS,
 M_SUMS_WIDTH, M_FINAL, M_FINAL_WIDTH, M_FAILED) = range(14)
ACCUMULATE_FRAME = 14


def _accumulate_block(model, data, first, frame_address):
    """mjb_apply's function: accumulate_batch for the block of vehicles from `first` on of the frame at
    `frame_address` (frame[M_FAILED] set to 1 if it raised)."""
    frame = carray(pointer(frame_address), (ACCUMULATE_FRAME,), np.int64)
    n, size = frame[M_VEHICLES], frame[M_BLOCK]
    chunk = carray(pointer(frame[M_CHUNK]), (n, frame[M_CHUNK_ROWS], frame[M_CHUNK_WIDTH]), np.float64)
    rows = carray(pointer(frame[M_ROWS]), (n,), np.int64)
    at = carray(pointer(frame[M_AT]), (frame[M_AT_SIZE],), np.int64)
    fault_start = carray(pointer(frame[M_FAULT_START]), (n,), np.float64)
    sums = carray(pointer(frame[M_SUMS]), (n, frame[M_SUMS_WIDTH]), np.float64)
    final = carray(pointer(frame[M_FINAL]), (n, frame[M_FINAL_WIDTH]), np.float64)
    try:
        for v in range(first, min(first + size, n)):
            _accumulate(chunk[v], rows[v], at, fault_start[v], sums[v], final[v])
    except Exception:
        frame[M_FAILED] = 1


class PooledAccumulation:
    """accumulate_batch(chunk, rows, at, fault_start, sums, final) of fixed arrays on a MuJoCo batch's threads
    (hexarotor.engine.mjbatch.MjBatch.applier), `block` vehicles a call: the metrics of a batch's flush, each
    vehicle's sums bit for bit those of accumulate_batch (one vehicle is added by one thread)."""

    def __init__(self, batch, block: int, chunk: np.ndarray, rows: np.ndarray, at: np.ndarray,
                 fault_start: np.ndarray, sums: np.ndarray, final: np.ndarray) -> None:
        n = chunk.shape[0]
        self.arrays = (batch, chunk, rows, at, fault_start, sums, final)  # alive as long as the frame
        self.frame = frame = np.zeros(ACCUMULATE_FRAME, dtype=np.int64)
        frame[M_VEHICLES], frame[M_BLOCK] = n, block
        frame[M_CHUNK], frame[M_CHUNK_ROWS], frame[M_CHUNK_WIDTH] = address_of(chunk, "the chunk"), *chunk.shape[1:]
        frame[M_ROWS] = address_of(rows, "the flushed rows")
        frame[M_AT], frame[M_AT_SIZE] = address_of(at, "the metric columns"), at.shape[0]
        frame[M_FAULT_START] = address_of(fault_start, "the fault starts")
        frame[M_SUMS], frame[M_SUMS_WIDTH] = address_of(sums, "the sums"), sums.shape[1]
        frame[M_FINAL], frame[M_FINAL_WIDTH] = address_of(final, "the final window"), final.shape[1]
        self.apply = batch.applier(np.arange(0, n, block, dtype=np.int32), apply_function(_accumulate_block).address,
                                   frame.ctypes.data, "the metrics of a flush (a call a block of vehicles)")

    def __call__(self) -> None:
        """Add every vehicle's flushed rows (rows[v] of chunk[v]) to its sums."""
        self.apply()
        if self.frame[M_FAILED]:
            self.frame[M_FAILED] = 0
            raise RuntimeError("the metrics of a flush raised on MuJoCo's threads")


def metric_columns(layout) -> np.ndarray:
    """The `at` argument of the accumulation kernels for a log layout."""
    return np.array([layout.columns[name].start for name in READ], dtype=np.int64)


def final_window(control_rate: float) -> int:
    """Control steps in the final window."""
    return max(1, round(FINAL_WINDOW * control_rate))


class MetricsAccumulator:
    """A log sink: feed it every chunk in order, then call `result()`. A batch hands every vehicle's accumulator a
    row of shared arrays (`sums`, `final`) and adds whole batches of chunks at once with `accumulate_batch`."""

    def __init__(self, control_rate: float, fault_start: float | None, sums: np.ndarray | None = None,
                 final: np.ndarray | None = None, rotors: int = 6) -> None:
        self.fault_start = fault_start
        self.final = np.zeros(final_window(control_rate)) if final is None else final
        self.sums = np.zeros(sums_size(rotors)) if sums is None else sums
        self.rotors = (self.sums.size - LAST_TRUE) // 2
        self.sums[:] = 0.0
        self.sums[MAX_THRUST] = -math.inf
        self.sums[LAST_TRUE:LAST_TRUE + self.rotors] = 1.0
        self.sums[LAST_TRUE + self.rotors:] = np.nan
        self.sums[LAST_ABOVE] = -math.inf
        self.control_period = 1.0 / control_rate
        self._at: np.ndarray | None = None

    @property
    def fault_start_or_inf(self) -> float:
        """The first fault's start (s), infinite without faults."""
        return math.inf if self.fault_start is None else self.fault_start

    def add(self, chunk: LogChunk) -> None:
        """Accumulate one chunk's rows."""
        if chunk.rows == 0:
            return
        if self._at is None:
            self._at = metric_columns(chunk.layout)
        _accumulate(chunk.data, chunk.rows, self._at, self.fault_start_or_inf, self.sums, self.final)

    def result(self) -> Metrics:
        """The metrics of everything added so far (None where nothing was logged)."""
        sums = self.sums
        steps = int(sums[STEPS])
        post_steps = int(sums[POST_STEPS])
        final_rows = min(int(sums[FINAL_COUNT]), self.final.size)
        post = post_steps > 0
        post_axis_sq = sums[POST_X:POST_Z + 1]
        recovery = None
        if steps and sums[LAST_SQ] < RECOVERY_THRESHOLD ** 2:
            start = 0.0 if self.fault_start is None else self.fault_start
            last_above = sums[LAST_ABOVE]
            recovery = 0.0 if last_above == -math.inf else max(0.0, last_above + self.control_period - start)
        return Metrics(
            position_rms_m=math.sqrt(sums[POSITION_SQ] / steps) if steps else None,
            position_max_m=math.sqrt(sums[POSITION_MAX_SQ]) if steps else None,
            attitude_rms_deg=math.degrees(math.sqrt(sums[ATTITUDE_SQ] / steps)) if steps else None,
            attitude_max_deg=math.degrees(math.sqrt(sums[ATTITUDE_MAX_SQ])) if steps else None,
            post_fault_position_rms_m=math.sqrt(post_axis_sq.sum() / post_steps) if post else None,
            post_fault_position_max_m=math.sqrt(sums[POST_MAX_SQ]) if post else None,
            post_fault_axis_rms_m=np.sqrt(post_axis_sq / post_steps).tolist() if post else None,
            final_position_rms_m=math.sqrt(self.final[:final_rows].mean()) if final_rows else None,
            max_thrust_n=float(sums[MAX_THRUST]) if steps else None,
            saturated_fraction=int(sums[SATURATED_STEPS]) / steps if steps else None,
            effectiveness_true=sums[LAST_TRUE:LAST_TRUE + self.rotors].tolist(),
            effectiveness_estimate=[None if not math.isfinite(v) else float(v)
                                    for v in sums[LAST_TRUE + self.rotors:]],
            recovery_time_s=recovery,
            attitude_angle_rms_deg=math.degrees(math.sqrt(sums[ANGLE_SQ] / steps)) if steps else None,
            attitude_angle_max_deg=math.degrees(math.sqrt(sums[ANGLE_MAX_SQ])) if steps else None,
        )
