"""Where everything lives in the engine's per-vehicle rows, generated from the rotor count N.

Every vehicle of a batch has an integer row (`ints[v]`: flags, counters, kind numbers, the (start, end) of each
plug-in's block in its float row, then its N actuator ids) and a float row (`work[v]`: its log row, scratch,
vehicle constants, then each plug-in's parameter and state block). The offsets below are the only place that
knows them: the generated kernel imports these names (numba freezes module globals as constants) and the Python
side of the engine reads the same ones. `WorkLayout` checks that no two sections overlap.
"""

import itertools
from dataclasses import dataclass, field

from hexarotor.physics.rotors import FEEDBACK_EXTRAS

# The integer row: one int64 each, then the actuator ids from IDS (N of them).
ACTIVE, PENDING, STEPS_DONE, STEPS_TOTAL, MASK, SINGULAR = range(6)
CONTROLLER_KIND, ALLOCATION_KIND, POSITION_KIND, ATTITUDE_KIND = 6, 7, 8, 9
# (start, end) in work[v] of each block
CONTROLLER_BLOCK, POSITION_BLOCK, ATTITUDE_BLOCK, FAULT_BLOCK, ALLOCATION_BLOCK, STATE_BLOCK = 10, 12, 14, 16, 18, 20
EVENTS = 22  # events the kernel wrote for the vehicle at this step
SENSOR_BLOCK = 23  # (start, end)
SENSOR_KIND, FAULT_KIND = 25, 26
ISOLATED = 27  # bit i: the allocator declares rotor i + 1 failed (its Λ̂ᵢ = 0)
DISTURBANCE_BLOCK, DISTURBANCE_KIND, DISTURBANCE_DRAWS = 28, 30, 31  # (start, end), kind (−1: none), first draw
OFFSETS = 32  # 1 when the vehicle's faults set thrust offsets (stuck, bias)
DROPPED = 33  # events the kernel could not store (its event rows were full): reported, never silently lost
ROTOR_BLOCK = 34  # (start, end) of the rotor stage's row (hexarotor.physics.rotors)
GROUND_BLOCK = 36  # (start, end) of the ground stage's row (hexarotor.physics.ground)
CONTACT = 38  # 1: the vehicle is near the floor, its physics steps with contact detection on
SENSOR_LOG = 39  # (start, end) in work[v] of the sensor model's log columns (its readings), (0, 0) for none
IDS = 41  # actuator ids of rotors 1…N


def int_width(rotors: int) -> int:
    """Integers per vehicle row."""
    return IDS + rotors


#: The step kernel returns events · ACTIVE_BASE + active vehicles.
ACTIVE_BASE = 1 << 24


def event_capacity(rotors: int) -> int:
    """Event rows one vehicle may write in one control step: a saturation change and an isolation per rotor, a
    divergence or state failure, a singularity change, a ground event, and room for one more of each."""
    return 2 * rotors + 6


# Entries of the shared `layout` array (column offsets of the row and of the vehicle's sections, the same for
# every vehicle of a batch).
(L_WIDTH, L_TIME, L_POSITION, L_REFERENCE, L_WRENCH, L_THRUST, L_V0, L_V, L_NORM, L_STATE, L_REFERENCES, L_ERRORS,
 L_WRENCH_DESIRED, L_COMMAND, L_ESTIMATE, L_SATURATED, L_EFFECTIVENESS, L_SCRATCH, L_CONSTS, L_ERRORS_END, L_BODY,
 L_ROTORS, L_ROTOR_SPEED) = range(23)
LAYOUT_SIZE = 23

# The scratch section of work[v], from layout[L_SCRATCH]: fixed part first, then N thrust offsets, then the
# disturbance wrench (6) and the wind velocity (3, world, m/s; zero without wind), then the N clipped commands the
# rotor stage reads.
S_MEASURED, S_ROTATION, S_XI, S_V0, S_ENERGY, S_OFFSETS = 0, 16, 25, 31, 32, 33
#: The measured state the stages share: the state (12), then the IMU's specific force at the centre of mass (3,
#: body frame, bias-corrected) and 1 where the sensor model gives it (the onboard suite with its filter), else 0.
MEASURED_SIZE = 16
#: The disturbance's section: the wrench (6), then the wind velocity (3) for the rotors' aerodynamics.
DISTURBANCE_SIZE = 9


def scratch_disturbance(rotors: int) -> int:
    """Offset of the disturbance wrench (6) and wind (3) in the scratch section."""
    return S_OFFSETS + rotors


def scratch_command(rotors: int) -> int:
    """Offset of the clipped thrust commands (N) in the scratch section."""
    return scratch_disturbance(rotors) + DISTURBANCE_SIZE


# The rotor-speed feedback a controller or allocator may ask for (hexarotor.controllers.kernel): N speeds, then
# FEEDBACK_EXTRAS (its source and age), hexarotor.physics.rotors.speed_feedback.


def scratch_feedback(rotors: int) -> int:
    """Offset of the rotor-speed feedback (N + FEEDBACK_EXTRAS) in the scratch section."""
    return scratch_command(rotors) + rotors


def scratch_size(rotors: int) -> int:
    """Floats of the scratch section."""
    return scratch_feedback(rotors) + rotors + FEEDBACK_EXTRAS


# The constants section of work[v], from layout[L_CONSTS]: B (6×N, row-major), T_min (N), T_max (N), divergence
# limit (m).
def consts_thrust_min(rotors: int) -> int:
    return 6 * rotors


def consts_thrust_max(rotors: int) -> int:
    return 7 * rotors


def consts_limit(rotors: int) -> int:
    return 8 * rotors


def consts_size(rotors: int) -> int:
    return 8 * rotors + 1


@dataclass(frozen=True)
class WorkLayout:
    """The sections of a vehicle's float row for a log row of `log_width` floats and N rotors."""

    log_width: int
    rotors: int
    sections: dict[str, tuple[int, int]] = field(init=False, compare=False)

    def __post_init__(self) -> None:
        scratch = self.log_width
        consts = scratch + scratch_size(self.rotors)
        blocks = consts + consts_size(self.rotors)
        sections = {"log": (0, self.log_width), "scratch": (scratch, consts), "consts": (consts, blocks)}
        object.__setattr__(self, "sections", sections)

    @property
    def scratch(self) -> int:
        return self.sections["scratch"][0]

    @property
    def consts(self) -> int:
        return self.sections["consts"][0]

    @property
    def blocks(self) -> int:
        """Where the plug-ins' blocks start."""
        return self.sections["consts"][1]

    def overlapping(self) -> list[tuple[str, str]]:
        """Pairs of sections that overlap (none, by construction; a test holds it)."""
        items = sorted(self.sections.items(), key=lambda item: item[1])
        return [(a, b) for (a, (_, end)), (b, (start, _)) in itertools.pairwise(items) if start < end]
