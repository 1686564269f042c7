"""Load the hexarotor MJCF and produce parameter variants by editing it with mujoco.MjSpec.

The XML in models/ is the single source of the default parameters; an override replaces one of them, and
everything the controller needs (m, J, B) is read back from the compiled model (hexarotor.vehicle).
"""

import math
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np

#: The shipped MJCF files (the repository's models/, installed as the package data `hexarotor.models`).
MODELS_DIR = Path(str(files("hexarotor.models")))
SCENE_PATH = MODELS_DIR / "scene.xml"
ROTOR_COUNT = 6
VEHICLE_BODY = "hexarotor"
#: Ranges of the vehicle parameters the model accepts (SI). Below the minima MuJoCo's own checks (mjMINVAL) or the
#: geometry (arms collapsing into the hub) fail; above the maxima B loses rank to round-off.
MIN_ARM_LENGTH, MAX_ARM_LENGTH = 0.01, 1000.0
MIN_MASS = 1e-4  # kg
MIN_INERTIA = 1e-9  # kg·m²
MAX_DRAG_COEFFICIENT = 10.0  # m


class VehicleError(ValueError):
    """A vehicle parameter the model cannot take: `key` names it (a VehicleOverrides field, or "" for the
    vehicle as a whole) and `reason` says why and what is allowed."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}" if key else reason)
        self.key = key
        self.reason = reason


def rotor_site(i: int) -> str:
    """Name of rotor i's site (i = 1…6)."""
    return f"rotor_{i}"


def rotor_actuator(i: int) -> str:
    """Name of rotor i's thrust actuator (i = 1…6)."""
    return f"thrust_{i}"


@dataclass(frozen=True)
class VehicleOverrides:
    """Optional replacements for the model's parameters; None keeps the value in models/hexarotor.xml.

    tilt_deg: rotor tilt α (deg, magnitude; its sign alternates rotor to rotor). arm_length: m. mass: kg.
    inertia: principal moments (kg·m², three values). drag_coefficient: γ (m, drag torque per newton).
    max_thrust: N per rotor. thrust_limits: False removes the 0…max_thrust clamp (the thesis's ideal actuators).
    motor_time_constant: s, 0 = no motor lag.
    """

    tilt_deg: float | None = None
    arm_length: float | None = None
    mass: float | None = None
    inertia: tuple[float, float, float] | None = None
    drag_coefficient: float | None = None
    max_thrust: float | None = None
    thrust_limits: bool | None = None
    motor_time_constant: float | None = None

    def __post_init__(self) -> None:
        def number(key: str, value: float | None, ok: bool, allowed: str) -> None:
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value) and ok):
                raise VehicleError(key, f"must be {allowed}, got {value!r}")

        number("tilt_deg", self.tilt_deg, self.tilt_deg is not None and 0.0 <= self.tilt_deg < 90.0,
               "a number in [0, 90) deg")
        number("arm_length", self.arm_length,
               self.arm_length is not None and MIN_ARM_LENGTH <= self.arm_length <= MAX_ARM_LENGTH,
               f"a number in [{MIN_ARM_LENGTH:g}, {MAX_ARM_LENGTH:g}] m")
        number("mass", self.mass, self.mass is not None and self.mass >= MIN_MASS, f"a number ≥ {MIN_MASS:g} kg")
        number("drag_coefficient", self.drag_coefficient,
               self.drag_coefficient is not None and 0.0 <= self.drag_coefficient <= MAX_DRAG_COEFFICIENT,
               f"a number in [0, {MAX_DRAG_COEFFICIENT:g}] m")
        number("max_thrust", self.max_thrust, self.max_thrust is not None and self.max_thrust > 0.0,
               "a number > 0 N")
        number("motor_time_constant", self.motor_time_constant,
               self.motor_time_constant is not None and self.motor_time_constant >= 0.0, "a number ≥ 0 s")
        if self.inertia is not None:
            moments = tuple(self.inertia)
            if len(moments) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) and v >= MIN_INERTIA
                                            for v in moments):
                raise VehicleError("inertia", f"must be three numbers ≥ {MIN_INERTIA:g} kg·m², got {self.inertia!r}")
            for i, moment in enumerate(moments):
                others = sum(moments) - moment
                if moment > others * (1.0 + 1e-12):
                    raise VehicleError(
                        "inertia",
                        f"{list(moments)} is not a physical body: each principal moment must be at most the sum of "
                        f"the other two (moment {i + 1} is {moment:g} > {others:g})",
                    )


def _quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    result = np.empty(4)
    mujoco.mju_mulQuat(result, a, b)
    return result


def rotor_spin(i: int) -> float:
    """σᵢ: +1 for a counter-clockwise rotor seen from above (odd i), −1 for clockwise (even i)."""
    return 1.0 if i % 2 == 1 else -1.0


def rotor_frame(index: int, arm_length: float, tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation quaternion (w, x, y, z) of rotor `index` (1…6) in the body frame.

    The frame is Rz(ψᵢ)·Rx(−σᵢα): x along the arm, z the thrust axis cos α e₃ + σᵢ sin α tᵢ.
    """
    psi = (index - 1) * math.pi / 3.0
    spin = rotor_spin(index)
    position = arm_length * np.array([math.cos(psi), math.sin(psi), 0.0])
    yaw = np.array([math.cos(psi / 2), 0.0, 0.0, math.sin(psi / 2)])
    roll = np.array([math.cos(-spin * tilt / 2), math.sin(-spin * tilt / 2), 0.0, 0.0])
    return position, _quat_multiply(yaw, roll)


def _current_geometry(spec: mujoco.MjSpec) -> tuple[float, float]:
    """Arm length (m) and tilt (rad) of rotor 1 in the spec as written."""
    compiled = spec.compile()
    site = compiled.site(rotor_site(1))
    axis = np.empty(9)
    mujoco.mju_quat2Mat(axis, site.quat)
    return float(np.linalg.norm(site.pos)), float(math.acos(np.clip(axis[8], -1.0, 1.0)))


def _set_frame(element: mujoco.MjsSite | mujoco.MjsGeom, position: np.ndarray, quat: np.ndarray) -> None:
    element.pos = position
    element.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # else the XML's axisangle wins
    element.quat = quat


def build_spec(overrides: VehicleOverrides = VehicleOverrides(), scene: Path = SCENE_PATH) -> mujoco.MjSpec:
    """The scene's MjSpec with the overrides applied (not compiled)."""
    spec = mujoco.MjSpec.from_file(str(scene))
    if overrides.tilt_deg is not None or overrides.arm_length is not None:
        arm_length, tilt = _current_geometry(spec)
        if overrides.arm_length is not None:
            arm_length = overrides.arm_length
        if overrides.tilt_deg is not None:
            tilt = math.radians(overrides.tilt_deg)
        for i in range(1, ROTOR_COUNT + 1):
            position, quat = rotor_frame(i, arm_length, tilt)
            _set_frame(spec.site(rotor_site(i)), position, quat)
            _set_frame(spec.geom(f"propeller_{i}"), position, quat)
            spec.geom(f"arm_{i}").fromto = np.concatenate([np.zeros(3), position])
    body = spec.body(VEHICLE_BODY)
    if overrides.mass is not None:
        body.mass = overrides.mass
    if overrides.inertia is not None:
        body.inertia = np.asarray(overrides.inertia, dtype=float)
    for i in range(1, ROTOR_COUNT + 1):
        actuator = spec.actuator(rotor_actuator(i))
        if overrides.drag_coefficient is not None:
            gear = np.array(actuator.gear, dtype=float)
            gear[5] = -rotor_spin(i) * overrides.drag_coefficient
            actuator.gear = gear
        if overrides.max_thrust is not None:
            actuator.ctrlrange = actuator.forcerange = [0.0, overrides.max_thrust]
        if overrides.thrust_limits is not None:
            actuator.ctrllimited = actuator.forcelimited = (
                mujoco.mjtLimited.mjLIMITED_TRUE if overrides.thrust_limits else mujoco.mjtLimited.mjLIMITED_FALSE
            )
        if overrides.motor_time_constant is not None:
            if overrides.motor_time_constant > 0.0:
                actuator.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
                actuator.dynprm[0] = overrides.motor_time_constant
            else:
                actuator.dyntype = mujoco.mjtDyn.mjDYN_NONE
                actuator.actearly = False
    # The hover keyframe's motor states only exist for lagged motors; keep it consistent with the actuators.
    if overrides.motor_time_constant is not None and overrides.motor_time_constant <= 0.0:
        for key in spec.keys:
            key.act = []
    return spec


def build_model(overrides: VehicleOverrides = VehicleOverrides(), scene: Path = SCENE_PATH) -> mujoco.MjModel:
    """Compile the scene with the overrides applied. Each call returns a fresh, independent MjModel.

    Raises VehicleError when MuJoCo refuses the result (the overrides' own checks should make that rare)."""
    try:
        return build_spec(overrides, scene).compile()
    except ValueError as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise VehicleError("", f"MuJoCo cannot compile this vehicle: {first_line}") from None
