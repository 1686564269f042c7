"""The Python side of the px4 controller and the px4_mixer allocation: their parameter rows built from PX4's
parameters and the vehicle (its allocation matrix B and thrust limits), and the check that the vehicle flies a
PX4 mixer geometry."""

from dataclasses import dataclass, field

import numpy as np

from ..allocation.base import StatelessAllocator, no_energy
from ..kernel import KernelSpec
from .attitude_control import attitude_gains
from .geometries import GEOMETRIES, mixer_rows
from .mixer import SATURATION_SIZE
from .position_control import position_gains, thrust_limits
from .rate_control import rate_gains
from .stack import (
    ERROR_FIELDS,
    ROW,
    SETTINGS_SIZE,
    STATE_SIZE,
    T_AIRMODE,
    T_ATTITUDE,
    T_DT,
    T_FACTOR,
    T_HOVER,
    T_POSITION,
    lowpass_coefficients,
    px4_kernel,
    px4_mixer_kernel,
    scratch_size,
)

#: The parameters the stack reads, by loop (hexarotor.px4.parameters.DEFAULTS has each one's v1.12.3 default).
POSITION_PARAMETERS = ("MPC_XY_P", "MPC_Z_P", "MPC_XY_VEL_P_ACC", "MPC_XY_VEL_I_ACC", "MPC_XY_VEL_D_ACC",
                       "MPC_Z_VEL_P_ACC", "MPC_Z_VEL_I_ACC", "MPC_Z_VEL_D_ACC", "MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP",
                       "MPC_Z_VEL_MAX_DN", "MPC_THR_MIN", "MPC_THR_MAX", "MPC_THR_HOVER", "MPC_TILTMAX_AIR")
STACK_PARAMETERS = (*POSITION_PARAMETERS, "MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_YAW_WEIGHT", "MC_ROLLRATE_MAX",
                    "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX",
                    *(f"MC_{a}RATE_{t}" for a in ("ROLL", "PITCH", "YAW") for t in ("P", "I", "D", "FF", "K")),
                    "MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM", "IMU_DGYRO_CUTOFF", "MC_AIRMODE",
                    "THR_MDL_FAC")


def vehicle_geometry(allocation_matrix: np.ndarray) -> str | None:
    """The PX4 mixer geometry whose rotor table decouples this vehicle's roll, pitch, yaw and thrust (in PX4's
    motor order), or None."""
    b = np.asarray(allocation_matrix)
    frd = np.vstack([b[3], -b[4], -b[5], b[2]])  # roll, pitch, yaw torque and thrust, FRD
    for name in GEOMETRIES:
        table = mixer_rows(name).reshape(-1, 4)
        if table.shape[0] != b.shape[1]:
            continue
        mixed = frd @ table
        off = mixed - np.diag(np.diag(mixed))
        if np.all(np.diag(mixed) > 0.0) and np.abs(off).max() <= 1e-6 * np.abs(np.diag(mixed)).max():
            return name
    return None


@dataclass(frozen=True, eq=False)
class Px4Controller:
    """PX4 v1.12.3's position, attitude and rate loops (hexarotor.controllers.px4.stack) for a vehicle with the
    allocation matrix B (6×N, N per newton), rotor thrust limits T_max (N) and the mixer geometry `geometry`,
    flown at a control period `dt` (s) with the loops' rates (Hz) and PX4's `parameters` (name → value)."""

    allocation_matrix: np.ndarray
    thrust_max: np.ndarray
    geometry: str
    dt: float
    parameters: dict[str, float]
    position_rate: float = 100.0
    attitude_rate: float = 250.0
    provenance: dict[str, dict[str, object]] = field(default_factory=dict)

    name = "px4"
    error_fields = ERROR_FIELDS

    def __post_init__(self) -> None:
        p = self.parameters
        rotors = mixer_rows(self.geometry)
        b = np.asarray(self.allocation_matrix, dtype=np.float64)
        wrench_map = b @ np.diag(np.asarray(self.thrust_max, dtype=np.float64)) @ rotors.reshape(-1, 4)
        settings = np.zeros(SETTINGS_SIZE)
        settings[T_DT] = self.dt
        settings[T_POSITION] = self.position_rate * self.dt
        settings[T_ATTITUDE] = self.attitude_rate * self.dt
        settings[T_HOVER] = p["MPC_THR_HOVER"]
        settings[T_FACTOR] = p["THR_MDL_FAC"]
        settings[T_AIRMODE] = p["MC_AIRMODE"]
        row = ROW.pack({"settings": settings, "position": position_gains(p), "limits": thrust_limits(p),
                        "attitude": attitude_gains(p), "rate": rate_gains(p),
                        "filter": lowpass_coefficients(1.0 / self.dt, p["IMU_DGYRO_CUTOFF"]), "mixer": rotors,
                        "map": wrench_map.ravel(), "state": np.zeros(STATE_SIZE),
                        "scratch": np.zeros(scratch_size(b.shape[1]))})
        object.__setattr__(self, "_row", row)

    def kernel(self) -> KernelSpec:
        """The batched engine's kernel and this controller's row (its state section starts at zero)."""
        return KernelSpec(px4_kernel, self._row.copy())

    def derived_settings(self) -> dict[str, object]:
        """What the stack flies with: the mixer geometry, the loops' rates, and every PX4 parameter it read with
        where it came from (the file, or PX4 v1.12.3's default)."""
        return {"mixer_geometry": self.geometry, "position_rate": self.position_rate,
                "attitude_rate": self.attitude_rate, "px4_parameters": self.provenance}

    def compute(self, state, rotation, reference, wrench_out, adaptation_signal_out, errors_out) -> float:
        """One step from Python (its state in this object's row)."""
        return px4_kernel(np.concatenate([state, np.zeros(4)]) if len(state) == 12 else state, rotation,
                          reference, self._row, wrench_out, adaptation_signal_out, errors_out)


class Px4MixerAllocator(StatelessAllocator):
    """PX4 v1.12.3's mixer as the allocation: the px4 controller's normalised controls (ξ[0:4]) mixed with the
    geometry's rotor table, each rotor's thrust T_max ((1 − f) u + f u²) of its command u (THR_MDL_FAC f)."""

    name = "px4_mixer"

    def __init__(self, allocation_matrix: np.ndarray, thrust_max: np.ndarray, geometry: str, thrust_factor: float,
                 airmode: int) -> None:
        super().__init__(allocation_matrix)
        rotors = mixer_rows(geometry)
        n = rotors.size // 4
        self._row = np.concatenate([rotors, np.asarray(thrust_max, dtype=np.float64), [thrust_factor, airmode],
                                    np.zeros(2 * n + SATURATION_SIZE)])

    def allocate(self, wrench_desired, adaptation_signal, dt, thrust_out, estimate_out) -> None:
        px4_mixer_kernel(wrench_desired, adaptation_signal, dt, self._row, np.empty(0), np.ones(len(thrust_out)),
                         np.zeros(16), thrust_out, estimate_out)

    def kernel(self) -> KernelSpec:
        return KernelSpec(px4_mixer_kernel, self._row.copy(), energy=no_energy)
