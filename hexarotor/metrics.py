"""Tracking and actuation metrics, accumulated chunk by chunk (bounded memory for any run length).

Position and attitude errors are computed from the true state and the reference (not the controller's view):
e_x = X_d − X (m) and e_η = η_d − η (each angle wrapped to (−π, π], reported in degrees). RMS values are over
control steps.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from hexarotor.controllers.kinematics import wrap_angle
from hexarotor.log import LogChunk

#: Length (s) of the window `final_position_rms_m` covers: the last seconds of the run.
FINAL_WINDOW = 5.0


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

    def to_json(self) -> dict:
        """Plain JSON-ready dict."""
        return asdict(self)


class MetricsAccumulator:
    """A log sink: feed it every chunk in order, then call `result()`."""

    def __init__(self, control_rate: float, fault_start: float | None) -> None:
        self.fault_start = fault_start
        self._final = np.zeros(max(1, round(FINAL_WINDOW * control_rate)))
        self._final_count = 0
        self._steps = 0
        self._position_sq = 0.0
        self._position_max = 0.0
        self._attitude_sq = 0.0
        self._attitude_max = 0.0
        self._post_steps = 0
        self._post_axis_sq = np.zeros(3)
        self._post_max = 0.0
        self._max_thrust = -math.inf
        self._saturated_steps = 0
        self._last_true = np.ones(6)
        self._last_estimate = np.full(6, np.nan)

    def add(self, chunk: LogChunk) -> None:
        """Accumulate one chunk's rows."""
        if chunk.rows == 0:
            return
        position_error = chunk.reference_position - chunk.position
        position_sq = np.einsum("ij,ij->i", position_error, position_error)
        attitude_error = wrap_angle(chunk.reference_attitude - chunk.attitude)
        attitude_sq = np.einsum("ij,ij->i", attitude_error, attitude_error)
        self._steps += chunk.rows
        self._position_sq += float(position_sq.sum())
        self._position_max = max(self._position_max, float(np.sqrt(position_sq.max())))
        self._attitude_sq += float(attitude_sq.sum())
        self._attitude_max = max(self._attitude_max, float(np.sqrt(attitude_sq.max())))
        if self.fault_start is not None:
            after = chunk.time >= self.fault_start
            if after.any():
                self._post_steps += int(after.sum())
                self._post_axis_sq += (position_error[after] ** 2).sum(axis=0)
                self._post_max = max(self._post_max, float(np.sqrt(position_sq[after].max())))
        slots = (self._final_count + np.arange(chunk.rows)) % self._final.size
        self._final[slots[-self._final.size :]] = position_sq[-self._final.size :]
        self._final_count += chunk.rows
        self._max_thrust = max(self._max_thrust, float(chunk.thrust_command.max()))
        self._saturated_steps += int(chunk.saturated.any(axis=1).sum())
        self._last_true = chunk.effectiveness[-1].copy()
        self._last_estimate = chunk.effectiveness_estimate[-1].copy()

    def result(self) -> Metrics:
        """The metrics of everything added so far (None where nothing was logged)."""
        steps = self._steps
        final_rows = min(self._final_count, self._final.size)
        post = self._post_steps > 0
        return Metrics(
            position_rms_m=math.sqrt(self._position_sq / steps) if steps else None,
            position_max_m=self._position_max if steps else None,
            attitude_rms_deg=math.degrees(math.sqrt(self._attitude_sq / steps)) if steps else None,
            attitude_max_deg=math.degrees(self._attitude_max) if steps else None,
            post_fault_position_rms_m=math.sqrt(self._post_axis_sq.sum() / self._post_steps) if post else None,
            post_fault_position_max_m=self._post_max if post else None,
            post_fault_axis_rms_m=np.sqrt(self._post_axis_sq / self._post_steps).tolist() if post else None,
            final_position_rms_m=math.sqrt(self._final[:final_rows].mean()) if final_rows else None,
            max_thrust_n=self._max_thrust if steps else None,
            saturated_fraction=self._saturated_steps / steps if steps else None,
            effectiveness_true=self._last_true.tolist(),
            effectiveness_estimate=[None if not math.isfinite(v) else float(v) for v in self._last_estimate],
        )
