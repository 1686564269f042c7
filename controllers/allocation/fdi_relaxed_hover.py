"""Fault detection and isolation with a degraded mode: when the rotor fdi declares failed leaves a vehicle that
cannot hover with yaw held (ACAI ≤ 0: a quadrotor, a PNPNPN hexarotor), the relaxed hover of Mueller & D'Andrea
(controllers/relaxed_hover.py) is switched in; otherwise the constrained allocation flies the others, as fdi does.

In the relaxed mode the allocator flies the vehicle itself from the measured state: it holds the position where
the failure was declared (a PD law, the cascade controller's default position gains), points the primary axis n̄
along the desired force, lets the vehicle spin about it, and ignores the controller's wrench (which asks for a yaw
the rotors can no longer give). It is designed per rotor when built: `designs` holds, for each rotor whose loss
alone makes ACAI ≤ 0, the equilibrium and the LQR gain (None where no relaxed hover exists within the thrust range).
"""

import numpy as np
from numba import njit

from ..kernel import section
from ..kinematics import rotation_entries
from ..relaxed_hover import STATES, RelaxedHover, row_size
from .base import StatelessAllocator
from .constrained import MATRIX, THRUST_MAX, THRUST_MIN, constrained_thrust
from .fdi import ROW as FDI_ROW
from .fdi import DetectorSettings, FdiAllocator, apply_told, declared_at, detect_failures, state_size
from .linear import solve_in_place
from .wrench_observer import remember_command

#: The parameter row: fdi's, then the relaxed mode's: k_x, k_v (N/m, N·s/m), m g (N), J_xx, J_yy, J_zz (kg·m²),
#: then per rotor a flag (1: a design exists) and its `RelaxedHover.row`.
ROW = FDI_ROW.then("relaxed")
RELAXED = ROW.index("relaxed")
KX, KV, WEIGHT, INERTIA_X, INERTIA_Y, INERTIA_Z, HEADER = range(7)


def relaxed_state_size(rotors: int) -> int:
    """fdi's state row, then the held position (3), whether it is latched (1), whether the spin-up is over (1),
    and scratch for the spin-up's solve (12)."""
    return state_size(rotors) + 5 + 12


#: The spin-up ends (and the LQR takes over, latched) once the spin about n̄ reaches this fraction of ω̄ (Mueller &
#: D'Andrea switch at 10 of 18.9 rad/s).
SPUN_UP = 0.5
#: The spin-up's tilt loop: natural frequency (rad/s) and damping ratio on the axis of least inertia.
TILT_FREQUENCY, TILT_DAMPING = 15.0, 0.85


@njit(cache=True)
def spin_up_thrust(p: np.ndarray, measured: np.ndarray, lost: int, nu: tuple, force: float, scratch: np.ndarray,
                   thrust_out: np.ndarray) -> None:
    """Before the spin has built up: hold the thrust axis (body z) along the target ν with a PD law on the tilt,
    give yaw up, and solve (F_z, M_x, M_y) exactly on the remaining rotors (least Σf²); the thrust pattern's yaw
    torque spins the vehicle up (Mueller & D'Andrea spin up on the two rotors beside the lost one)."""
    rotors = thrust_out.shape[0]
    matrix = section(p, MATRIX)
    rel = section(p, RELAXED)
    jx, jy = rel[INERTIA_X], rel[INERTIA_Y]
    k_r = TILT_FREQUENCY ** 2 * min(jx, jy)
    w = (measured[9], measured[10], measured[11])
    # e_z × ν: the rotation that brings body z onto ν (body frame), and the gyroscopic term's x, y
    tilt = (-nu[1], nu[0])
    gyro = ((rel[INERTIA_Z] - jy) * w[1] * w[2], (jx - rel[INERTIA_Z]) * w[0] * w[2])
    target = (force * nu[2],
              k_r * tilt[0] - 2.0 * TILT_DAMPING * np.sqrt(k_r * jx) * w[0] + gyro[0],
              k_r * tilt[1] - 2.0 * TILT_DAMPING * np.sqrt(k_r * jy) * w[1] + gyro[1])
    gram = scratch[0:9]
    y = scratch[9:12]
    for r in range(3):
        y[r] = target[r]
        for c in range(3):
            acc = 0.0
            for k in range(rotors):
                if k != lost:
                    acc += matrix[rotors * (2 + r) + k] * matrix[rotors * (2 + c) + k]
            gram[3 * r + c] = acc
    ok = solve_in_place(gram, y, 3)
    low, high = section(p, THRUST_MIN), section(p, THRUST_MAX)
    for k in range(rotors):
        command = 0.0
        if ok and k != lost:
            for r in range(3):
                command += matrix[rotors * (2 + r) + k] * y[r]
        thrust_out[k] = min(max(command if k != lost else 0.0, low[k]), high[k])


@njit(cache=True)
def relaxed_thrust(p: np.ndarray, state: np.ndarray, measured: np.ndarray, lost: int, thrust_out: np.ndarray,
                   estimate_out: np.ndarray) -> None:
    """The relaxed hover's thrusts for the declared rotor `lost` (its design exists)."""
    rotors = thrust_out.shape[0]
    rel = section(p, RELAXED)
    base = HEADER + lost * (1 + row_size(rotors)) + 1
    hold = declared_at(rotors) + rotors  # fdi's state row ends with the declared flags
    if state[hold + 3] == 0.0:  # latch the position where the failure was declared
        for i in range(3):
            state[hold + i] = measured[i]
        state[hold + 3] = 1.0
    a = (rel[KX] * (state[hold] - measured[0]) - rel[KV] * measured[3],
         rel[KX] * (state[hold + 1] - measured[1]) - rel[KV] * measured[4],
         rel[KX] * (state[hold + 2] - measured[2]) - rel[KV] * measured[5] + rel[WEIGHT])
    norm = max(np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), 1e-9)
    r = rotation_entries(measured[6], measured[7], measured[8])
    nu = ((r[0] * a[0] + r[3] * a[1] + r[6] * a[2]) / norm, (r[1] * a[0] + r[4] * a[1] + r[7] * a[2]) / norm,
          (r[2] * a[0] + r[5] * a[1] + r[8] * a[2]) / norm)  # the target direction in the body frame
    thrust = rel[base:base + rotors]
    axis = rel[base + rotors:base + rotors + 3]
    rate = rel[base + rotors + 3]
    tangents = rel[base + rotors + 4:base + rotors + 10]
    gain = rel[base + rotors + 10:base + rotors + 10 + STATES * rotors]
    dn = (nu[0] - axis[0], nu[1] - axis[1], nu[2] - axis[2])
    x = (measured[9] - rate * axis[0], measured[10] - rate * axis[1],
         dn[0] * tangents[0] + dn[1] * tangents[1] + dn[2] * tangents[2],
         dn[0] * tangents[3] + dn[1] * tangents[4] + dn[2] * tangents[5])
    spin = measured[9] * axis[0] + measured[10] * axis[1] + measured[11] * axis[2]  # Ω·n̄
    if state[hold + 4] == 0.0:
        if abs(spin) < SPUN_UP * abs(rate) or spin * rate < 0.0:
            spin_up_thrust(p, measured, lost, nu, norm, state[hold + 5:hold + 17], thrust_out)
            for j in range(rotors):
                estimate_out[j] = 0.0 if j == lost else 1.0
            return
        state[hold + 4] = 1.0
    scale = norm / rel[WEIGHT]
    low, high = section(p, THRUST_MIN), section(p, THRUST_MAX)
    for j in range(rotors):
        if j == lost:
            thrust_out[j] = min(max(0.0, low[j]), high[j])
            continue
        command = scale * thrust[j]
        for i in range(STATES):
            command -= gain[STATES * j + i] * x[i]  # x: a homogeneous tuple, indexable in numba
        thrust_out[j] = min(max(command, low[j]), high[j])
    for j in range(rotors):
        estimate_out[j] = 0.0 if j == lost else 1.0


@njit(cache=True, _nrt=False)
def fdi_relaxed_hover_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """fdi's detection; then the relaxed hover when one rotor is declared and it has a design, else fdi's
    constrained allocation without the declared rotors."""
    rotors = thrust_out.shape[0]
    detect_failures(dt, p, state, measured, rotors)
    flags = declared_at(rotors)
    lost, count = -1, 0
    for i in range(rotors):
        if state[flags + i] > 0.0:
            lost, count = i, count + 1
    rel = section(p, RELAXED)
    if count == 1 and rel[HEADER + lost * (1 + row_size(rotors))] == 1.0:
        relaxed_thrust(p, state, measured, lost, thrust_out, estimate_out)
    else:
        for i in range(rotors):
            estimate_out[i] = 0.0 if state[flags + i] > 0.0 else 1.0
        apply_told(p, state, rotors, dt, estimate_out)
        constrained_thrust(p, estimate_out, wrench_desired, thrust_out)
    remember_command(section(p, THRUST_MIN), section(p, THRUST_MAX), state, thrust_out)


class FdiRelaxedHoverAllocator(FdiAllocator):
    """fdi, with the relaxed hover of `designs` (one per rotor, None where the loss keeps ACAI > 0 or no relaxed
    hover exists) switched in when that rotor alone is declared failed. Position gains k_x (N/m), k_v (N·s/m)."""

    name = "fdi_relaxed_hover"
    function = fdi_relaxed_hover_kernel

    def __init__(self, allocation_matrix: np.ndarray, weights: np.ndarray, thrust_min: np.ndarray,
                 thrust_max: np.ndarray, mass: float, inertia: np.ndarray, gravity: float,
                 motor_time_constants: np.ndarray, settings: DetectorSettings,
                 designs: list[RelaxedHover | None], position_gain: float, velocity_gain: float) -> None:
        StatelessAllocator.__init__(self, allocation_matrix)
        rotors = self.rotor_count
        if len(designs) != rotors:
            raise ValueError(f"designs: one per rotor ({rotors}), got {len(designs)}")
        self.designs = tuple(designs)
        values = self._detector_values(weights, thrust_min, thrust_max, mass, inertia, gravity, motor_time_constants,
                                       settings)
        blocks = [np.concatenate([[1.0], d.row()]) if d is not None else np.zeros(1 + row_size(rotors))
                  for d in designs]
        values["relaxed"] = np.concatenate([[position_gain, velocity_gain, mass * gravity],
                                            np.diag(np.asarray(inertia, dtype=float).reshape(3, 3)), *blocks])
        self._values, self._row = values, ROW
        self._use(ROW.pack(values), np.zeros(relaxed_state_size(rotors)))
