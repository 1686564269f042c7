"""Allocation with priorities under saturation: PX4's sequential desaturation
(`ControlAllocationSequentialDesaturation`) on any number of rotors and on four (flat) or six axes.

The mix M = B⁺ (N×6) is the pseudo-inverse of B with the axes that B cannot act on independently dropped (PX4's
`dropDependentAxes`, in the priority order thrust, roll, pitch, lateral forces, yaw). Then, per control step, with
u = M W and a column mₐ of M for axis a, "desaturating along a" adds k mₐ with the k that best brings the rotors
back inside [T_min, T_max] (k = k_min + k_max over the rotors out of range, applied, then half of it again):

- airmode "off": mix without yaw; desaturate along thrust (only reducing it), then roll, then pitch; add yaw.
- airmode "roll_pitch" (the default): mix without yaw; desaturate along thrust, up or down (the lower bound is
  handled by raising thrust, so roll and pitch authority is kept at low thrust); add yaw.
- airmode "roll_pitch_yaw": the full mix; desaturate along thrust, then along yaw.

"Add yaw": u += m_yaw W_yaw, desaturate along yaw against an upper bound raised by 15 % of the range (PX4's
MINIMUM_YAW_MARGIN), then along thrust (only reducing it) against the true bounds. Yaw is given up first. Blind to
faults, like the nominal allocation; the physics clips what is still out of range.
"""

import numpy as np
from numba import njit

from ..kernel import KernelSpec, RowLayout, section
from .base import StatelessAllocator, no_energy, pseudo_inverse
from .linear import drop_dependent_axes

AIRMODES = ("off", "roll_pitch", "roll_pitch_yaw")
#: PX4's MINIMUM_YAW_MARGIN: the yaw step may use 15 % of the range above the upper bound; thrust then takes it back.
YAW_MARGIN = 0.15
FX, FY, FZ, MX, MY, MZ = range(6)
#: The parameter row: the mix M (N×6), T_min (N), T_max (N), the airmode (0, 1, 2), and the widened upper bound (N,
#: scratch).
ROW = RowLayout.of("mix", "thrust_min", "thrust_max", "airmode", "widened")
MIX, THRUST_MIN, THRUST_MAX, AIRMODE, WIDENED = range(5)


def kept_axes(allocation_matrix: np.ndarray) -> np.ndarray:
    """1 for each axis of B (6) kept by `drop_dependent_axes`, 0 for one dropped or unused."""
    matrix = np.asarray(allocation_matrix, dtype=np.float64)
    kept = np.zeros(6)
    drop_dependent_axes((matrix @ matrix.T).ravel(), np.zeros(48), kept)
    return kept


def priority_mix(allocation_matrix: np.ndarray) -> np.ndarray:
    """M (N×6): the pseudo-inverse of B with its dependent axes dropped (their columns zero)."""
    matrix = np.asarray(allocation_matrix, dtype=np.float64)
    return pseudo_inverse(matrix * kept_axes(matrix)[:, None])


@njit(cache=True)
def desaturation_gain(vector: np.ndarray, thrust: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """k_min + k_max over the rotors out of [low, high], k = (bound − uᵢ)/vᵢ (PX4's computeDesaturationGain)."""
    largest = 0.0
    for i in range(thrust.shape[0]):
        largest = max(largest, abs(vector[i]))
    k_min = 0.0
    k_max = 0.0
    for i in range(thrust.shape[0]):
        if abs(vector[i]) <= 1e-9 * largest:
            continue  # this rotor does not move along the vector
        if thrust[i] < low[i]:
            k = (low[i] - thrust[i]) / vector[i]
            k_min, k_max = min(k_min, k), max(k_max, k)
        if thrust[i] > high[i]:
            k = (high[i] - thrust[i]) / vector[i]
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


@njit(cache=True)
def desaturate(thrust: np.ndarray, mix: np.ndarray, axis: int, low: np.ndarray, high: np.ndarray,
               reduce_only: bool) -> None:
    """Move u along M's column `axis` to reduce saturation: the gain, then half the gain recomputed (PX4's
    desaturateActuators). reduce_only: never along +column (for the thrust axis: never add thrust)."""
    n = thrust.shape[0]
    column = mix[axis::6]
    for attempt in range(2):
        gain = desaturation_gain(column, thrust, low, high)
        if reduce_only and gain > 0.0:
            return
        scale = gain if attempt == 0 else 0.5 * gain
        for i in range(n):
            thrust[i] += scale * column[i]


@njit(cache=True)
def prioritized_thrust(p: np.ndarray, wrench: np.ndarray, thrust_out: np.ndarray) -> None:
    """λ by sequential desaturation for the desired wrench (6, body frame); p: `ROW`."""
    n = thrust_out.shape[0]
    mix, low, high = section(p, MIX), section(p, THRUST_MIN), section(p, THRUST_MAX)
    airmode = int(section(p, AIRMODE)[0])
    last = 6 if airmode == 2 else 5  # the first mix leaves yaw out unless airmode covers it
    for i in range(n):
        acc = 0.0
        for j in range(last):
            acc += mix[6 * i + j] * wrench[j]
        thrust_out[i] = acc
    if airmode == 2:
        desaturate(thrust_out, mix, FZ, low, high, False)
        desaturate(thrust_out, mix, MZ, low, high, False)
        return
    if airmode == 1:
        desaturate(thrust_out, mix, FZ, low, high, False)
    else:
        desaturate(thrust_out, mix, FZ, low, high, True)
        desaturate(thrust_out, mix, MX, low, high, False)
        desaturate(thrust_out, mix, MY, low, high, False)
    widened = section(p, WIDENED)
    for i in range(n):
        thrust_out[i] += mix[6 * i + MZ] * wrench[MZ]
        widened[i] = high[i] + YAW_MARGIN * (high[i] - low[i])
    desaturate(thrust_out, mix, MZ, low, widened, False)
    desaturate(thrust_out, mix, FZ, low, high, True)


@njit(cache=True, _nrt=False)
def prioritized_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel: sequential desaturation; no estimate (NaN)."""
    prioritized_thrust(p, wrench_desired, thrust_out)
    for i in range(estimate_out.shape[0]):
        estimate_out[i] = np.nan


class PrioritizedAllocator(StatelessAllocator):
    """PX4's sequential desaturation for B (6×N) and the thrust range [T_min, T_max] (N, finite), with `airmode`
    one of AIRMODES."""

    name = "prioritized"
    has_estimate = False

    def __init__(self, allocation_matrix: np.ndarray, thrust_min: np.ndarray, thrust_max: np.ndarray,
                 airmode: str = "roll_pitch") -> None:
        # not StatelessAllocator's B⁺: B may have dependent rows (an opposite pair stopped); the mix drops them
        self.allocation_matrix = np.array(allocation_matrix, dtype=np.float64)
        if airmode not in AIRMODES:
            raise ValueError(f"airmode must be one of {', '.join(AIRMODES)}, got {airmode!r}")
        low, high = np.asarray(thrust_min, dtype=np.float64), np.asarray(thrust_max, dtype=np.float64)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ValueError("the prioritized allocation needs finite thrust limits (it desaturates against them)")
        self.mix = self.allocation_inverse = priority_mix(self.allocation_matrix)
        self.kept_axes = kept_axes(self.allocation_matrix)
        self._row = ROW.pack({"mix": self.mix, "thrust_min": low, "thrust_max": high,
                              "airmode": float(AIRMODES.index(airmode)), "widened": np.zeros(low.size)})

    def allocate(self, wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float,
                 thrust_out: np.ndarray, estimate_out: np.ndarray) -> None:
        """λ by sequential desaturation; no estimate (NaN)."""
        prioritized_kernel(wrench_desired, adaptation_signal, dt, self._row, np.empty(0), np.ones(thrust_out.size),
                           np.zeros(12), thrust_out, estimate_out)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and parameters."""
        return KernelSpec(prioritized_kernel, self._row.copy(), energy=no_energy)
