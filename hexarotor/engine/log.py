"""The per-control-step log: fixed-size chunks of one float64 row per step, with named columns.

A run fills one preallocated chunk at a time and hands each full chunk to its sinks (metrics, recorder), so
memory stays bounded however long the run. Column layout (all SI, radians, body frame for wrenches):
"""

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

#: (name, width) of the controller's tracking errors, as the default controller (backstepping) declares them; a
#: controller names its own with `error_fields`, and they take this place in the row.
DEFAULT_ERROR_FIELDS: tuple[tuple[str, int], ...] = (
    ("position_error", 3),  # e_x = X_d − X (controller's view)
    ("velocity_error", 3),  # e₁ = u₁ − v
    ("attitude_error", 3),  # e_η = η_d − η, yaw wrapped
    ("angular_velocity_error", 3),  # e₂ = u₂ − ω
)

#: The width of the per-rotor fields below: N, the rotor count of the layout.
ROTORS = -1
#: The fields one column per rotor wide.
ROTOR_FIELDS = ("thrust_command", "thrust_delivered", "rotor_speed", "effectiveness", "effectiveness_estimate",
                "saturated")

#: (name, width) of every logged quantity, in row order (the controller's error fields stand where
#: DEFAULT_ERROR_FIELDS are); `allocator_state` has the allocator's width.
FIELDS: tuple[tuple[str, int], ...] = (
    ("time", 1),  # s
    ("position", 3),  # world, m
    ("velocity", 3),  # world, m/s
    ("attitude", 3),  # ZYX Euler (roll, pitch, yaw), rad
    ("angular_velocity", 3),  # body, rad/s
    ("reference_position", 3),
    ("reference_velocity", 3),
    ("reference_acceleration", 3),
    ("reference_attitude", 3),
    ("reference_attitude_rate", 3),
    ("reference_attitude_acceleration", 3),
    ("reference_rotation", 9),  # R_d, body to world, row-major (the attitude reference's rotation form)
    ("reference_body_rate", 3),  # Ω_d, body, rad/s
    ("reference_body_acceleration", 3),  # Ω̇_d, body, rad/s²
    *DEFAULT_ERROR_FIELDS,
    ("wrench_desired", 6),  # W_des = [F; M], N and N·m
    ("wrench_delivered", 6),  # B · delivered thrust
    ("thrust_command", ROTORS),  # allocator output before limits, N (one column per rotor)
    ("thrust_delivered", ROTORS),  # the impulse MuJoCo applied over the step / its length (faults, motor), N
    ("rotor_speed", ROTORS),  # ω at the row's time, rad/s (NaN for a thrust_lag rotor)
    ("effectiveness", ROTORS),  # true Λ
    ("effectiveness_estimate", ROTORS),  # Λ̂ (NaN when the allocator has none)
    ("saturated", ROTORS),  # 1 where the command was clipped to the thrust range
    ("lyapunov_baseline", 1),  # V₀
    ("lyapunov", 1),  # V = V₀ + (1/2δ) tr(Θ̃ᵀΛΘ̃) with the true Λ (V₀ for non-adaptive allocators)
    ("adaptation_norm", 1),  # ‖Θ̂‖_F
)

# Contiguous groups the control step writes in place (their order in FIELDS is relied on).
STATE_FIELDS = ("position", "velocity", "attitude", "angular_velocity")
REFERENCE_FIELDS = tuple(name for name, _ in FIELDS if name.startswith("reference_"))


@dataclass(frozen=True)
class LogLayout:
    """Column slices of a log row; `allocator_state_size` extra columns hold the allocator's parameters,
    `error_fields` are the controller's own tracking-error columns, the per-rotor fields are `rotor_count` wide, and
    `sensor_columns` (one value each) end the row."""

    allocator_state_size: int = 0
    error_fields: tuple[tuple[str, int], ...] = DEFAULT_ERROR_FIELDS
    rotor_count: int = 6
    #: The sensor model's own columns (one value each: the onboard suite's readings and estimate), after the
    #: allocator's state.
    sensor_columns: tuple[str, ...] = ()
    columns: dict[str, slice] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        default = {name for name, _ in DEFAULT_ERROR_FIELDS}
        before = [f for f in FIELDS if f[0] not in default][: FIELDS.index(DEFAULT_ERROR_FIELDS[0])]
        after = [f for f in FIELDS if f[0] not in default][len(before):]
        columns, start = {}, 0
        for name, width in (*before, *self.error_fields, *after, ("allocator_state", self.allocator_state_size),
                            *((column, 1) for column in self.sensor_columns)):
            width = self.rotor_count if width == ROTORS else width
            if name in columns:
                raise ValueError(f"log column {name!r} is declared twice (a controller's error field?)")
            columns[name] = slice(start, start + width)
            start += width
        object.__setattr__(self, "columns", columns)

    @property
    def width(self) -> int:
        """Floats per row."""
        return self.columns["allocator_state"].stop + len(self.sensor_columns)

    def span(self, names: Iterable[str]) -> slice:
        """The one slice covering consecutive fields `names`."""
        names = tuple(names)
        first, last = self.columns[names[0]], self.columns[names[-1]]
        covered = sum(self.columns[n].stop - self.columns[n].start for n in names)
        if covered != last.stop - first.start:
            raise ValueError(f"fields {names} are not contiguous")
        return slice(first.start, last.stop)


class LogChunk:
    """Up to `capacity` consecutive rows. Columns are read as attributes: `chunk.position` (rows × 3)."""

    def __init__(self, layout: LogLayout, capacity: int, data: np.ndarray | None = None) -> None:
        """`data`: the (capacity × layout.width) rows to hold, e.g. a view of a batch's chunk (default: zeros)."""
        self.layout = layout
        self.data = np.zeros((capacity, layout.width)) if data is None else data
        self.rows = 0
        self.index = 0  # sequence number of this chunk in the run

    @property
    def capacity(self) -> int:
        """Rows the chunk can hold."""
        return self.data.shape[0]

    def column(self, name: str) -> np.ndarray:
        """The filled rows of one field (rows × width; a view)."""
        return self.data[: self.rows, self.layout.columns[name]]

    def __getattr__(self, name: str) -> np.ndarray:
        if name != "layout" and name in self.layout.columns:
            values = self.column(name)
            return values[:, 0] if values.shape[1] == 1 and name != "allocator_state" else values
        raise AttributeError(name)


def concatenate(chunks: Iterable[LogChunk]) -> LogChunk:
    """One chunk holding the rows of several (for short runs and tests)."""
    chunks = list(chunks)
    merged = LogChunk(chunks[0].layout, sum(c.rows for c in chunks))
    merged.data[:] = np.concatenate([c.data[: c.rows] for c in chunks])
    merged.rows = merged.capacity
    return merged
