"""A rotor table (models/README.md) from a PX4 vehicle's parameters: `hexarotor airframe from-px4`.

From the control allocation's parameters (PX4 v1.13 and later): `CA_ROTOR_COUNT` and, for each rotor i (0-based
in PX4, i + 1 here), `CA_ROTORi_PX/PY/PZ` (m, FRD), `CA_ROTORi_AX/AY/AZ` (the thrust axis, FRD; PX4's default
(0, 0, −1)), `CA_ROTORi_KM` (drag torque per newton, positive for a counter-clockwise rotor seen from above) and
`CA_ROTORi_CT` (thrust at full command: thrust = CT u², u ∈ [0, 1]). From a log without them (v1.12 and earlier):
the geometry of the mixer that `SYS_AUTOSTART` names, scaled by the arm length given. FRD becomes the testbed's
FLU by a turn of π about x: (x, y, z) → (x, −y, −z), for positions and axes alike; a rotor's spin seen from the tip
of its axis is the same either way."""

import math

from hexarotor.controllers.px4.geometries import AUTOSTART_MIXERS, POSITIONS
from hexarotor.errors import UsageError
from hexarotor.px4.parameters import Px4Parameters

#: PX4's defaults of the control allocation's rotor parameters (src/modules/control_allocator/module.yaml).
CA_DEFAULTS = {"AX": 0.0, "AY": 0.0, "AZ": -1.0, "KM": 0.05, "CT": 6.5, "PZ": 0.0}


def _flu(vector: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = vector
    return (x, -y if y else 0.0, -z if z else 0.0)


def airframe_from_px4(parameters: Px4Parameters, mass: float, inertia: tuple[float, float, float], *,
                      name: str, thrust_max: float | None = None, arm_length: float | None = None,
                      time_constant: float | None = None) -> str:
    """The airframe file's text. `thrust_max` (N per rotor) overrides CA_ROTORi_CT; a log without CA_ parameters
    needs it and `arm_length` (m, hub to centre). `time_constant` (s) is the motors' lag (default 0.02, said)."""
    source = parameters.source
    if not (math.isfinite(mass) and mass > 0.0):
        raise UsageError(f"--mass: must be a positive number of kilograms, got {mass:g}")
    if len(inertia) != 3 or not all(math.isfinite(v) and v > 0.0 for v in inertia):
        raise UsageError(f"--inertia: must be three positive numbers IXX IYY IZZ (kg·m²), got {list(inertia)}")
    lag = 0.02 if time_constant is None else time_constant
    if not (math.isfinite(lag) and 0.0 <= lag <= 10.0):
        raise UsageError(f"--time-constant: must be 0 to 10 s, got {lag:g}")
    given = parameters.values.get("CA_ROTOR_COUNT")
    if given is not None and not (float(given).is_integer() and 1 <= given <= 64):
        raise UsageError(f"{source}: CA_ROTOR_COUNT: must be a whole number of rotors, 1 to 64, got {given:g}")
    count = int(given or 0)
    rotors, notes = [], []
    if count > 0:
        origin = f"{source}: CA_ROTOR_COUNT = {count}, CA_ROTORi_PX/PY/PZ/AX/AY/AZ/KM/CT (FRD → FLU)"
        for i in range(count):
            def value(key: str, i=i) -> float:
                name_i = f"CA_ROTOR{i}_{key}"
                if name_i in parameters.values:
                    return parameters.values[name_i]
                if key in CA_DEFAULTS:
                    notes.append(f"{name_i} absent: PX4's default {CA_DEFAULTS[key]:g}")
                    return CA_DEFAULTS[key]
                raise UsageError(f"{source}: {name_i}: missing (CA_ROTOR_COUNT is {count})")

            km, ct = value("KM"), value("CT")
            if not ct > 0.0 and thrust_max is None:
                raise UsageError(f"{source}: CA_ROTOR{i}_CT: must be positive (the rotor's thrust at full command, "
                                 f"N), got {ct:g}")
            axis = (value("AX"), value("AY"), value("AZ"))
            if not math.hypot(*axis) > 1e-9:
                raise UsageError(f"{source}: CA_ROTOR{i}_AX/AY/AZ: the thrust axis must not be zero")
            rotors.append({"position": _flu((value("PX"), value("PY"), value("PZ"))),
                           "axis": _flu(axis),
                           "spin": "ccw" if km > 0.0 else "cw", "torque_ratio": abs(km),
                           "thrust_max": ct if thrust_max is None else thrust_max})
        if thrust_max is not None:
            notes.append(f"thrust_max {thrust_max:g} N from --thrust-max (not CA_ROTORi_CT)")
    else:
        autostart = int(parameters.values.get("SYS_AUTOSTART", 0))
        geometry = AUTOSTART_MIXERS.get(autostart)
        if geometry is None:
            known = ", ".join(str(a) for a in sorted(AUTOSTART_MIXERS))
            raise UsageError(f"{source}: no CA_ROTOR_COUNT, and SYS_AUTOSTART {autostart} is not an airframe whose "
                             f"mixer geometry the testbed knows (known: {known})")
        missing = [option for option, given in (("--arm-length", arm_length), ("--thrust-max", thrust_max))
                   if given is None]
        if missing:
            raise UsageError(f"{source}: a log without CA_ parameters (PX4 v1.12 and earlier) gives the mixer's "
                             f"shape, not its size or thrust: give {' and '.join(missing)}")
        if not (math.isfinite(arm_length) and arm_length > 0.0):
            raise UsageError(f"--arm-length: must be a positive number of metres, got {arm_length:g}")
        table = POSITIONS[geometry]
        origin = (f"{source}: SYS_AUTOSTART {autostart} → mixer {geometry} (PX4 v1.12's geometries/{geometry}.toml),"
                  f" scaled by --arm-length {arm_length:g} m (FRD → FLU)")
        for position, axis, spin in table["rotors"]:
            rotors.append({"position": _flu(tuple(arm_length * v for v in position)), "axis": _flu(axis),
                           "spin": spin, "torque_ratio": table["cm"], "thrust_max": thrust_max})
    if thrust_max is not None and not (math.isfinite(thrust_max) and thrust_max > 0.0):
        raise UsageError(f"--thrust-max: must be a positive number of newtons, got {thrust_max:g}")
    header = [
        f"# Written by `hexarotor airframe from-px4` from {origin}.",
        f"# From the options, not the file (PX4's parameters do not hold them): mass {mass:g} kg, inertia "
        f"{' '.join(f'{v:g}' for v in inertia)} kg·m², motor time constant {lag:g} s"
        + ("" if time_constant is not None else " (the testbed's default: give --time-constant)") + ".",
        *(f"# {note}." for note in notes),
        "# Rotors in PX4's order (CA_ROTOR0 or motor 1 first); FLU: x forward, y left, z up.",
    ]
    lines = [*header, f'name = "{name}"',
             f'description = "from PX4 parameters ({len(rotors)} rotors)"', "", "[body]", f"mass = {mass!r}",
             f"inertia = [{inertia[0]!r}, {inertia[1]!r}, {inertia[2]!r}]", "", "[defaults]",
             f"time_constant = {lag!r}", "thrust_min = 0.0"]
    for rotor in rotors:
        position, axis = rotor["position"], rotor["axis"]
        lines += ["", "[[rotor]]", f"position = [{position[0]!r}, {position[1]!r}, {position[2]!r}]",
                  f"axis = [{axis[0]!r}, {axis[1]!r}, {axis[2]!r}]", f'spin = "{rotor["spin"]}"',
                  f"thrust_max = {rotor['thrust_max']!r}", f"torque_ratio = {rotor['torque_ratio']!r}"]
    return "\n".join(lines) + "\n"
