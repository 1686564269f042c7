"""Each metric on a hand-made log whose answer is known, fed whole and in uneven chunks."""

import math

import numpy as np
import pytest

from hexarotor.log import LogChunk, LogLayout
from hexarotor.metrics import MetricsAccumulator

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
    assert m.post_fault_position_rms_m == pytest.approx(0.3, rel=1e-12)
    assert m.post_fault_position_max_m == pytest.approx(0.3, rel=1e-12)
    assert m.post_fault_axis_rms_m == pytest.approx([0.1, 0.2, 0.2], rel=1e-12)
    assert m.final_position_rms_m == pytest.approx(0.3, rel=1e-12)
    assert m.max_thrust_n == 12.5
    assert m.saturated_fraction == pytest.approx(30 / 200)
    assert m.effectiveness_true == [0.5, 1, 1, 1, 1, 0.7]
    assert m.effectiveness_estimate == [None] * 6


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
    from hexarotor.metrics import RECOVERY_THRESHOLD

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
