"""The multirotor geometries of PX4 v1.12.3's mixers: each rotor's roll, pitch, yaw and thrust scales as PX4's
`px_generate_mixers.py` generates them (normalised) from `src/lib/mixer/MultirotorMixer/geometries/*.toml`, the
rotors in PX4's motor order; and which mixer a `SYS_AUTOSTART` airframe flies."""

import numpy as np

S = 0.707107  # PX4's generated table rounds √½ to six digits
#: Mixer geometry → (roll, pitch, yaw, thrust) per rotor, PX4's motor order (quad_x: 1 front right CCW, 2 back
#: left CCW, 3 front left CW, 4 back right CW; its mock table in MultirotorMixer.cpp).
GEOMETRIES = {
    "quad_x": ((-S, S, 1.0, 1.0), (S, -S, 1.0, 1.0), (S, S, -1.0, 1.0), (-S, -S, -1.0, 1.0)),
}
#: Mixer geometry → each rotor's position (FRD, in units of the arm length), thrust axis (FRD) and spin, PX4's
#: motor order, and the drag-torque ratio Cm: src/lib/mixer/MultirotorMixer/geometries/<name>.toml.
POSITIONS = {
    "quad_x": {"cm": 0.05, "rotors": (((S, S, 0.0), (0.0, 0.0, -1.0), "ccw"), ((-S, -S, 0.0), (0.0, 0.0, -1.0), "ccw"),
                                       ((S, -S, 0.0), (0.0, 0.0, -1.0), "cw"), ((-S, S, 0.0), (0.0, 0.0, -1.0), "cw"))},
}
#: SYS_AUTOSTART → the mixer its airframe file sets (ROMFS/px4fmu_common/init.d/airframes, v1.12.3).
AUTOSTART_MIXERS = {
    3010: "quad_x",  # Quadrotor x (the SITL airframe, ROMFS/px4fmu_common/init.d-posix/airframes)
    4001: "quad_x",  # Generic Quadcopter
    4011: "quad_x",  # DJI Flame Wheel F450
    4014: "quad_x",  # S500
    4050: "quad_x",  # Generic 250 Racer
    4500: "quad_x",  # ClearPath
}


def mixer_rows(geometry: str) -> np.ndarray:
    """The mixer's rotor rows (N × 4 flat, hexarotor.controllers.px4.mixer) of a geometry."""
    if geometry not in GEOMETRIES:
        raise KeyError(f"unknown PX4 mixer geometry {geometry!r} (known: {', '.join(sorted(GEOMETRIES))})")
    return np.asarray(GEOMETRIES[geometry], dtype=np.float64).ravel()
