"""The multirotor geometries of PX4 v1.12.3's mixers: each rotor's roll, pitch, yaw and thrust scales as PX4's
`px_generate_mixers.py` generates them (normalised) from `src/lib/mixer/MultirotorMixer/geometries/*.toml`, the
rotors in PX4's motor order; and which mixer a `SYS_AUTOSTART` airframe flies."""

import numpy as np

S = 0.707107  # PX4's geometry files and generated tables round √½ to six digits
C, H = 0.866025, 0.5  # cos 30°, sin 30°
DOWN = (0.0, 0.0, -1.0)
#: Mixer geometry → the drag-torque ratio Cm and each rotor's position (FRD, in units of the arm length), thrust
#: axis (FRD) and spin, PX4's motor order: src/lib/mixer/MultirotorMixer/geometries/<name>.toml (v1.12.3).
POSITIONS = {
    "quad_x": {"cm": 0.05, "rotors": (((S, S, 0.0), DOWN, "ccw"), ((-S, -S, 0.0), DOWN, "ccw"),
                                       ((S, -S, 0.0), DOWN, "cw"), ((-S, S, 0.0), DOWN, "cw"))},
    "hex_x": {"cm": 0.05, "rotors": (((0.0, 1.0, 0.0), DOWN, "cw"), ((0.0, -1.0, 0.0), DOWN, "ccw"),
                                      ((C, -H, 0.0), DOWN, "cw"), ((-C, H, 0.0), DOWN, "ccw"),
                                      ((C, H, 0.0), DOWN, "ccw"), ((-C, -H, 0.0), DOWN, "cw"))},
}


def generated_table(geometry: dict) -> tuple[tuple[float, float, float, float], ...]:
    """The normalised mixer table (roll, pitch, yaw, thrust per rotor) PX4's px_generate_mixers.py makes of a
    geometry: the pseudo-inverse of its torque and thrust matrix, normalised by normalize_mix_px4 (roll and pitch
    by one scale, yaw by its largest entry, thrust so that it sums to N), written to six digits."""
    position = np.array([r[0] for r in geometry["rotors"]], dtype=float)
    axis = np.array([r[1] for r in geometry["rotors"]], dtype=float)
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    spin = np.array([[1.0 if r[2] == "ccw" else -1.0] for r in geometry["rotors"]])
    torque = (np.cross(position, axis) - geometry["cm"] * axis * spin).T
    mix = np.linalg.pinv(np.vstack([torque, axis.T]))
    norm, largest, total = np.linalg.norm(mix, axis=0), np.abs(mix).max(axis=0), mix.sum(axis=0)
    norm[0] = norm[1] = max(norm[0], norm[1]) / np.sqrt(mix.shape[0] / 2.0)
    norm[2] = largest[2]
    norm[3] = norm[4] = max(largest[3], largest[4])
    norm[5] = -total[5] / np.count_nonzero(mix[:, 5])
    norm[np.abs(norm) < 1e-3] = 1.0
    table = mix / norm
    return tuple((round(r[0], 6), round(r[1], 6), round(r[2], 6), round(-r[5], 6)) for r in table.tolist())


#: Mixer geometry → (roll, pitch, yaw, thrust) per rotor, PX4's motor order (quad_x: 1 front right CCW, 2 back
#: left CCW, 3 front left CW, 4 back right CW, as in MultirotorMixer.cpp's own table).
GEOMETRIES = {name: generated_table(geometry) for name, geometry in POSITIONS.items()}
#: SYS_AUTOSTART → the mixer its airframe file sets (ROMFS/px4fmu_common/init.d/airframes, v1.12.3).
AUTOSTART_MIXERS = {
    3010: "quad_x",  # Quadrotor x (the SITL airframe, ROMFS/px4fmu_common/init.d-posix/airframes)
    4001: "quad_x",  # Generic Quadcopter
    4011: "quad_x",  # DJI Flame Wheel F450
    4014: "quad_x",  # S500
    4050: "quad_x",  # Generic 250 Racer
    4500: "quad_x",  # ClearPath
    6001: "hex_x",  # Generic Hexacopter x geometry
}


def mixer_rows(geometry: str) -> np.ndarray:
    """The mixer's rotor rows (N × 4 flat, hexarotor.controllers.px4.mixer) of a geometry."""
    if geometry not in GEOMETRIES:
        raise KeyError(f"unknown PX4 mixer geometry {geometry!r} (known: {', '.join(sorted(GEOMETRIES))})")
    return np.asarray(GEOMETRIES[geometry], dtype=np.float64).ravel()
