"""Each metric on a hand-made log whose answer is known, fed whole and in uneven chunks."""

import math

import numpy as np
import pytest

from hexarotor.controllers.kinematics import rotation_entries
from hexarotor.engine.log import LogChunk, LogLayout
from hexarotor.engine.metrics import MetricsAccumulator

RATE = 10.0  # Hz: 200 rows = 20 s
ROWS = 200
FAULT = 8.0


def known_log() -> LogChunk:
    chunk = LogChunk(LogLayout(), ROWS)
    chunk.rows = ROWS
    t = np.arange(ROWS) / RATE
    chunk.column("time")[:, 0] = t
    before = t < FAULT
    chunk.column("position")[before] = (3.0, 4.0, 0.0)  # |e| = 5 m before the fault
    chunk.column("position")[~before] = (0.1, 0.2, -0.2)  # |e| = 0.3 m after it
    chunk.column("reference_attitude")[:, 0] = math.pi - 0.01
    chunk.column("attitude")[:, 0] = -math.pi + 0.01  # wrapped error 0.02 rad, not 2π − 0.02
    chunk.column("reference_rotation")[:] = rotation_entries(math.pi - 0.01, 0.0, 0.0)  # 0.02 rad about x
    chunk.column("thrust_command")[:] = 4.0
    chunk.column("thrust_command")[37, 2] = 12.5
    chunk.column("saturated")[10:40, 5] = 1.0  # 30 of 200 steps
    chunk.column("saturated")[20:25, 1] = 1.0  # overlapping: still 30 steps
    chunk.column("effectiveness")[:] = 1.0
    chunk.column("effectiveness")[-1] = (0.5, 1, 1, 1, 1, 0.7)
    chunk.column("effectiveness_estimate")[:] = np.nan
    return chunk


def split(chunk: LogChunk, size: int) -> list[LogChunk]:
    parts = []
    for start in range(0, chunk.rows, size):
        part = LogChunk(chunk.layout, size)
        rows = min(size, chunk.rows - start)
        part.data[:rows] = chunk.data[start : start + rows]
        part.rows = rows
        parts.append(part)
    return parts


@pytest.mark.parametrize("chunk_rows", [ROWS, 64, 7])
def test_metrics_known_answer(chunk_rows: int) -> None:
    accumulator = MetricsAccumulator(RATE, FAULT)
    for part in split(known_log(), chunk_rows):
        accumulator.add(part)
    m = accumulator.result()
    assert m.position_rms_m == pytest.approx(math.sqrt((80 * 25 + 120 * 0.09) / 200), rel=1e-12)
    assert m.position_max_m == pytest.approx(5.0, rel=1e-12)
    assert m.attitude_rms_deg == pytest.approx(math.degrees(0.02), rel=1e-9)
    assert m.attitude_max_deg == pytest.approx(math.degrees(0.02), rel=1e-9)
    assert m.attitude_angle_rms_deg == pytest.approx(math.degrees(0.02), rel=1e-9)
    assert m.attitude_angle_max_deg == pytest.approx(math.degrees(0.02), rel=1e-9)
    assert m.post_fault_position_rms_m == pytest.approx(0.3, rel=1e-12)
    assert m.post_fault_position_max_m == pytest.approx(0.3, rel=1e-12)
    assert m.post_fault_axis_rms_m == pytest.approx([0.1, 0.2, 0.2], rel=1e-12)
    assert m.final_position_rms_m == pytest.approx(0.3, rel=1e-12)
    assert m.max_thrust_n == 12.5
    assert m.saturated_fraction == pytest.approx(30 / 200)
    assert m.effectiveness_true == [0.5, 1, 1, 1, 1, 0.7]
    assert m.effectiveness_estimate == [None] * 6


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by `angle` (rad) about the unit vector `axis`."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


@pytest.mark.parametrize("chunk_rows", [ROWS, 7])
def test_the_attitude_angle_is_the_rotation_between_attitude_and_reference(chunk_rows: int) -> None:
    """Row k: the reference is the attitude turned back by a known angle about a random axis, at a random
    attitude (pitch up to ±89°), angles from 0 to 180°; so the angle's RMS and maximum are known."""
    rng = np.random.default_rng(3)
    chunk = known_log()
    angles = np.linspace(0.0, math.pi, ROWS)
    attitudes = rng.uniform([-math.pi, -1.55, -math.pi], [math.pi, 1.55, math.pi], size=(ROWS, 3))
    chunk.column("attitude")[:] = attitudes
    for k in range(ROWS):
        axis = rng.normal(size=3)
        rotation = np.array(rotation_entries(*attitudes[k])).reshape(3, 3)
        chunk.column("reference_rotation")[k] = (rotation @ rotation_about(axis / np.linalg.norm(axis),
                                                                           angles[k]).T).ravel()
    accumulator = MetricsAccumulator(RATE, FAULT)
    for part in split(chunk, chunk_rows):
        accumulator.add(part)
    m = accumulator.result()
    assert m.attitude_angle_rms_deg == pytest.approx(math.degrees(math.sqrt(np.mean(angles ** 2))), rel=1e-9)
    assert m.attitude_angle_max_deg == pytest.approx(180.0, rel=1e-9)


def test_one_rotation_written_two_ways_has_no_attitude_angle() -> None:
    """(φ, θ, ψ) = (180°, 0, 180°) and (0, 180°, 0) are the same rotation: the Euler errors are 180° each, the
    attitude angle is 0 (the flip case the Euler metric misreads)."""
    chunk = known_log()
    chunk.column("attitude")[:] = (math.pi, 0.0, math.pi)
    chunk.column("reference_attitude")[:] = (0.0, math.pi, 0.0)
    chunk.column("reference_rotation")[:] = rotation_entries(0.0, math.pi, 0.0)
    accumulator = MetricsAccumulator(RATE, FAULT)
    accumulator.add(chunk)
    m = accumulator.result()
    assert m.attitude_rms_deg == pytest.approx(math.sqrt(3) * 180.0, rel=1e-9)
    assert m.attitude_angle_max_deg < 1e-6


def test_final_window_covers_the_last_five_seconds() -> None:
    log = known_log()
    log.column("position")[-50:] = (0.0, 0.0, 0.0)  # exact tracking over the last 5 s only
    log.column("position")[-51] = (1.0, 0.0, 0.0)
    accumulator = MetricsAccumulator(RATE, None)
    for part in split(log, 33):
        accumulator.add(part)
    m = accumulator.result()
    assert m.final_position_rms_m == 0.0
    assert m.post_fault_position_rms_m is None
    assert m.post_fault_axis_rms_m is None
    assert m.post_fault_position_max_m is None


def test_short_run_final_window_is_the_whole_run() -> None:
    log = known_log()
    part = split(log, 30)[0]  # 3 s < 5 s window
    accumulator = MetricsAccumulator(RATE, FAULT)
    accumulator.add(part)
    assert accumulator.result().final_position_rms_m == pytest.approx(5.0)
    assert accumulator.result().post_fault_position_rms_m is None  # the fault time was never reached


@pytest.mark.parametrize("chunk_rows", [ROWS, 33])
def test_recovery_time_is_from_the_fault_until_the_error_stays_below_the_threshold(chunk_rows: int) -> None:
    from hexarotor.engine.metrics import RECOVERY_THRESHOLD

    log = known_log()  # |e| = 5 m before the fault at 8 s, 0.3 m after it
    t = log.time
    log.column("position")[t >= 12.0] = (0.0, 0.0, 0.9 * RECOVERY_THRESHOLD)  # below from t = 12 s on
    log.column("position")[np.isclose(t, 14.0)] = (0.0, 0.0, RECOVERY_THRESHOLD)  # one row at the threshold
    accumulator = MetricsAccumulator(RATE, FAULT)
    for part in split(log, chunk_rows):
        accumulator.add(part)
    assert accumulator.result().recovery_time_s == pytest.approx(14.1 - FAULT, abs=1e-12)
    # Above the threshold at the end: not recovered.
    never = MetricsAccumulator(RATE, FAULT)
    never.add(known_log())
    assert never.result().recovery_time_s is None
    # Without a fault it is the time to settle from t = 0; a flight that never leaves the band recovers at 0.
    calm = known_log()
    calm.column("position")[:] = calm.column("reference_position")
    settled = MetricsAccumulator(RATE, None)
    settled.add(calm)
    assert settled.result().recovery_time_s == 0.0
