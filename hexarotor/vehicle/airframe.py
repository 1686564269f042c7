"""The airframe: a vehicle as a rotor table (TOML), the one source of its geometry.

A file gives the rigid body (mass, inertia about the centre of mass) and one `[[rotor]]` table per rotor, numbered
1…N in file order (or a `[ring]` that generates them); a `[defaults]` table gives keys every rotor inherits. Frames:
body frame x forward, y left, z up, origin at the centre of mass; SI units; angles in keys ending `_deg`.
The MJCF is built from this table (hexarotor.vehicle.builder) and B from it (hexarotor.vehicle.effectiveness).
The schema is documented in models/README.md.
"""

import math
from dataclasses import dataclass, field, replace
from importlib.resources import files
from pathlib import Path

import numpy as np

from hexarotor.physics.rotors import MOTORS
from hexarotor.scenario.schema import Field, ScenarioError, Validator, read_toml
from hexarotor.vehicle import landing_gear as gear_table
from hexarotor.vehicle.landing_gear import MAX_FEET, Gear, LandingGear

#: The shipped airframes (the repository's models/airframes/, installed as package data).
AIRFRAMES_DIR = Path(str(files("hexarotor.models"))) / "airframes"
#: The airframe a scenario flies when it names none: the thesis's tilted hexarotor.
DEFAULT_AIRFRAME = "thesis_hexarotor"
#: Most rotors an airframe may have (PX4's allocator has 16 actuators; the engine sizes its rows from N and keeps
#: per-rotor flags in the bits of one 64-bit integer).
MAX_ROTORS = 32
SPINS = ("ccw", "cw")
MIN_MASS = 1e-4  # kg
MIN_INERTIA = 1e-9  # kg·m²
MAX_TORQUE_RATIO = 10.0  # m
#: Largest body damping (N·m·s/rad): far above any multirotor's (a 0.5 kg quadrotor's yaw: 2.75e-3), below what
#: explicit integration at 1 ms turns unstable for a small body.
MAX_ANGULAR_DAMPING = 10.0
#: Largest distance of a rotor from the centre of mass (m): beyond it B loses rank to round-off.
MAX_ROTOR_DISTANCE = 1000.0
#: Smallest distance between two rotors' hubs (m): two rotors in one place are one rotor counted twice (coaxial
#: pairs sit apart along z).
MIN_ROTOR_SEPARATION = 1e-6

#: Keys of one rotor (a [[rotor]] table, [defaults] or [ring]), with their defaults.
ROTOR_FIELDS = {
    "position": Field("vector", low=-MAX_ROTOR_DISTANCE, high=MAX_ROTOR_DISTANCE, unit="m",
                      doc="rotor hub, body frame, from the centre of mass"),
    "axis": Field("vector", default=None, unit="", doc="thrust direction, body frame (normalised on load); "
                  "default [0, 0, 1]"),
    "tilt_deg": Field("number", default=None, low=-180.0, high=180.0, unit="deg",
                      doc="instead of `axis`: the thrust axis is +z turned by this angle about the arm (the "
                          "horizontal direction from the centre of mass to the rotor), right-handed"),
    "spin": Field("string", choices=SPINS, doc="seen from the tip of `axis`; a ccw rotor's drag torque on the body "
                  "is −torque_ratio·f·axis, a cw one's +torque_ratio·f·axis"),
    "thrust_min": Field("number", default=0.0, low=-1e6, high=1e6, unit="N", doc="negative: reversible propeller"),
    "thrust_max": Field("number", default=10.0, low=-1e6, high=1e6, unit="N"),
    "torque_ratio": Field("number", default=0.016, low=0.0, high=MAX_TORQUE_RATIO, unit="m",
                          doc="drag torque per newton of thrust (k_Q / k_T)"),
    "time_constant": Field("number", default=0.02, low=0.0, high=10.0, unit="s",
                           doc="motor = \"thrust_lag\": first-order lag of the thrust; 0: none"),
    "propeller_radius": Field("number", default=0.115, low=0.0, low_open=True, high=100.0, unit="m",
                              doc="the drawn disc, and the radius R of the ground effect"),
    "motor": Field("string", default="thrust_lag", choices=MOTORS,
                   doc="thrust_lag: one lag in thrust (time_constant); speed: the rotor speed ω with k_T ω² thrust"),
    "thrust_coefficient": Field("number", default=None, low=0.0, low_open=True, high=1.0, unit="N/(rad/s)^2",
                                doc="motor = \"speed\": k_T, thrust k_T ω²"),
    "torque_coefficient": Field("number", default=None, low=0.0, low_open=True, high=1.0, unit="N m/(rad/s)^2",
                                doc="motor = \"speed\": k_Q, drag torque k_Q ω² (torque_ratio = k_Q / k_T)"),
    "time_constant_up": Field("number", default=None, low=0.0, low_open=True, high=10.0, unit="s",
                              doc="motor = \"speed\": τ while the speed rises"),
    "time_constant_down": Field("number", default=None, low=0.0, low_open=True, high=10.0, unit="s",
                                doc="motor = \"speed\": τ while it falls"),
    "speed_min": Field("number", default=0.0, low=0.0, high=1e5, unit="rad/s",
                       doc="motor = \"speed\": lowest commanded speed (thrust_min = k_T speed_min²)"),
    "speed_max": Field("number", default=None, low=0.0, low_open=True, high=1e5, unit="rad/s",
                       doc="motor = \"speed\": highest speed (thrust_max = k_T speed_max²)"),
    "rotor_inertia": Field("number", default=0.0, low=0.0, high=1.0, unit="kg m^2",
                           doc="motor = \"speed\": the spinning parts' inertia about the axis: the reaction torque of "
                               "ω̇ and the gyroscopic torque (0: none)"),
    "rotor_drag_coefficient": Field("number", default=0.0, low=0.0, high=1.0, unit="N s^2/m",
                                    doc="motor = \"speed\": H-force −k_D ω P v_air at the hub (PX4's "
                                        "rotorDragCoefficient; 0: none)"),
    "rolling_moment_coefficient": Field("number", default=0.0, low=0.0, high=1.0, unit="N s^2",
                                        doc="motor = \"speed\": rolling moment −k_roll ω P v_air (PX4's "
                                            "rollingMomentCoefficient; 0: none)"),
}
#: Keys only a rotor-speed motor reads, and the one only the thrust lag reads.
SPEED_KEYS = ("thrust_coefficient", "torque_coefficient", "time_constant_up", "time_constant_down", "speed_min",
              "speed_max", "rotor_inertia", "rotor_drag_coefficient", "rolling_moment_coefficient")
#: A derived thrust_min, thrust_max or torque_ratio may differ from a given one by this (relative) and agree.
DERIVED_TOLERANCE = 1e-6
BODY_FIELDS = {
    "mass": Field("number", low=MIN_MASS, high=1e6, unit="kg"),
    "inertia": Field("numbers", low=-1e6, high=1e6, unit="kg m^2",
                     doc="[Ixx, Iyy, Izz] or a full 3×3 list, body frame, about the centre of mass"),
    "angular_damping": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, high=MAX_ANGULAR_DAMPING, unit="N m s/rad",
                             doc="aerodynamic damping of the body rates: torque −D ω (body frame, per axis); the yaw "
                                 "damping a spinning vehicle without a rotor needs"),
    "drag_linear": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, high=1e3, unit="N s/m",
                         doc="body drag −D ⊙ v_b on the body-frame air velocity (per axis)"),
    "drag_quadratic": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, high=1e3, unit="N s^2/m^2",
                            doc="body drag −D ⊙ |v_b| ⊙ v_b on the body-frame air velocity (per axis)"),
    "ground_effect": Field("bool", default=False,
                           doc="Cheeseman–Bennett ground effect: thrust × 1/(1 − (R/4z)²) at hub height z above the "
                               "floor (z = 0), R = propeller_radius"),
}
VISUAL_FIELDS = {
    "hub_radius": Field("number", default=0.08, low=0.0, low_open=True, high=100.0, unit="m"),
    "hub_height": Field("number", default=0.05, low=0.0, low_open=True, high=100.0, unit="m"),
    "arm_radius": Field("number", default=0.012, low=0.0, low_open=True, high=10.0, unit="m"),
}
RING_FIELDS = {
    "count": Field("integer", low=1, high=MAX_ROTORS, doc="rotors on the ring"),
    "radius": Field("number", low=0.0, low_open=True, high=MAX_ROTOR_DISTANCE, unit="m"),
    "height": Field("number", default=0.0, low=-MAX_ROTOR_DISTANCE, high=MAX_ROTOR_DISTANCE, unit="m",
                    doc="z of the rotors"),
    "first_angle_deg": Field("number", default=0.0, low=-360.0, high=360.0, unit="deg",
                             doc="arm angle of rotor 1 from body x; rotor i at first + (i − 1)·360°/count, "
                                 "counter-clockwise seen from above"),
    "spin": Field("strings", doc='spins repeated around the ring, e.g. ["ccw", "cw"]'),
    "tilt_deg": Field("number_or_numbers", default=0.0, low=-180.0, high=180.0, unit="deg",
                      doc="tilt of each rotor about its arm (see the rotor key), a list repeated around the ring"),
}
TOP_FIELDS = {
    "name": Field("string", default=None, doc="defaults to the file name"),
    "description": Field("string", default=""),
}
TABLES = ("body", "defaults", "ring", "rotor", "visual", "battery", "landing_gear")
#: Keys of the optional [landing_gear] (hexarotor.vehicle.landing_gear): the feet, the only part of the vehicle
#: that touches the floor, and the touchdown it survives.
LANDING_GEAR_FIELDS = {
    "feet": Field("vectors", default=None, low=-MAX_ROTOR_DISTANCE, high=MAX_ROTOR_DISTANCE, unit="m",
                  doc="centres of the feet (spheres), body frame, from the centre of mass; default: four feet of the "
                      "vehicle's size (at 0.6 L from the z axis between the arms, below the propellers; L the arm "
                      "length); [] for none (the vehicle then flies through the floor)"),
    "foot_radius": Field("number", default=None, low=1e-3, high=10.0, unit="m",
                         doc="radius of each foot, at least 1 mm; default 0.05 L"),
    "impact_speed_max": Field("number", default=gear_table.DEFAULT_IMPACT_SPEED, low=0.0, low_open=True, high=1e3,
                              unit="m/s", doc="the fastest touchdown it survives: the lowest foot's speed into the "
                                              "floor (a drop from 0.2 m is 2 m/s); faster is a crash"),
    "impact_tilt_max_deg": Field("number", default=None, low=0.0, low_open=True, high=90.0, unit="deg",
                                 doc="the largest tilt (body z from world z) it survives touching down or standing; "
                                     "default: the gear's tip-over angle, at most 45°"),
}
#: Keys of the optional [battery] (rotor-speed motors only): its energy drains with the shaft power.
BATTERY_FIELDS = {
    "capacity_wh": Field("number", low=0.0, low_open=True, high=1e6, unit="W h", doc="the energy it holds"),
    "voltage_full": Field("number", low=0.0, low_open=True, high=1e4, unit="V", doc="its voltage full"),
    "voltage_empty": Field("number", low=0.0, low_open=True, high=1e4, unit="V",
                           doc="its voltage empty (below voltage_full); speed_max scales with V / voltage_full"),
    "efficiency": Field("number", default=0.8, low=0.0, low_open=True, high=1.0,
                        doc="motors and ESCs: electric power = shaft power Σ k_Q ω³ / efficiency"),
}


@dataclass(frozen=True)
class Rotor:
    """One rotor, body frame (x forward, y left, z up; origin at the centre of mass), SI.

    position: hub (m). axis: unit thrust direction. spin: "ccw" or "cw" seen from the tip of the axis.
    thrust_min, thrust_max: N (thrust_min < 0: reversible). torque_ratio: m, drag torque per newton.
    time_constant: s (0: no motor lag). tilt_deg: the tilt about the arm the axis came from, if the file gave one
    (the MJCF then states that rotation, so a table with tilts compiles to the hand-written thesis model exactly).
    motor: "thrust_lag" (time_constant) or "speed" (thrust_coefficient k_T N/(rad/s)², time constants up and down
    s, speed limits rad/s; thrust_min, thrust_max and torque_ratio then follow from them). rotor_inertia kg·m²,
    rotor_drag_coefficient N·s²/m (F = k_D ω v), rolling_moment_coefficient N·s² (M = k_R ω v): the speed motor's
    aerodynamics (0: none).
    """

    position: tuple[float, float, float]
    axis: tuple[float, float, float]
    spin: str
    thrust_min: float = 0.0
    thrust_max: float = 10.0
    torque_ratio: float = 0.016
    time_constant: float = 0.02
    tilt_deg: float | None = None
    propeller_radius: float = 0.115
    motor: str = "thrust_lag"
    thrust_coefficient: float = 0.0
    time_constant_up: float = 0.0
    time_constant_down: float = 0.0
    speed_min: float = 0.0
    speed_max: float = 0.0
    rotor_inertia: float = 0.0
    rotor_drag_coefficient: float = 0.0
    rolling_moment_coefficient: float = 0.0

    @property
    def spin_sign(self) -> float:
        """+1 for a counter-clockwise rotor, −1 for a clockwise one (its drag torque is −sign·ratio·f·axis)."""
        return 1.0 if self.spin == "ccw" else -1.0


@dataclass(frozen=True)
class Visual:
    """Sizes of the drawn body (m): the hub cylinder's radius and height, the arms' radius."""

    hub_radius: float = 0.08
    hub_height: float = 0.05
    arm_radius: float = 0.012


@dataclass(frozen=True)
class Airframe:
    """A vehicle: rigid body (mass kg; inertia 3×3 kg·m², body frame, about the centre of mass), its rotors 1…N,
    and whether MuJoCo clamps their thrust (`thrust_limits`; False: ideal actuators, the thesis's proof)."""

    name: str
    mass: float
    inertia: tuple[tuple[float, float, float], ...]
    rotors: tuple[Rotor, ...]
    description: str = ""
    visual: Visual = field(default_factory=Visual)
    thrust_limits: bool = True
    source: str = ""
    angular_damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_linear: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_quadratic: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ground_effect: bool = False
    #: [battery]: capacity (W·h; 0: none), full and empty voltages (V), efficiency.
    battery: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    #: [landing_gear] as the table gives it (`gear()` resolves the default of the vehicle's size).
    landing_gear: LandingGear = field(default_factory=LandingGear)

    @property
    def rotor_count(self) -> int:
        """N, the number of rotors."""
        return len(self.rotors)

    def positions(self) -> np.ndarray:
        """Rotor hubs (N×3, m, body frame)."""
        return np.array([r.position for r in self.rotors], dtype=float)

    def axes(self) -> np.ndarray:
        """Unit thrust axes (N×3, body frame)."""
        return np.array([r.axis for r in self.rotors], dtype=float)

    def propeller_radii(self) -> np.ndarray:
        """Propeller radii (N, m)."""
        return np.array([r.propeller_radius for r in self.rotors], dtype=float)

    def gear(self) -> Gear | None:
        """The landing gear resolved for these rotors (the default one follows the vehicle's size); None: no gear."""
        return gear_table.resolve(self.landing_gear, self.positions(), self.axes(), self.propeller_radii(),
                                  self.visual.hub_height)


def arm_direction(position: tuple[float, float, float]) -> np.ndarray | None:
    """The horizontal unit vector from the centre of mass towards a rotor hub, or None for a hub on the z axis."""
    length = math.hypot(position[0], position[1])  # correctly rounded: 0.25 for the thesis hubs, not 0.24999…
    return None if length == 0.0 else np.array([position[0] / length, position[1] / length, 0.0])


def tilted_axis(position: tuple[float, float, float], tilt_deg: float) -> tuple[float, float, float]:
    """+z turned by `tilt_deg` about the arm direction of `position` (right-handed): cos t e₃ + sin t (u × e₃)."""
    u = arm_direction(position)
    t = math.radians(tilt_deg)
    axis = math.cos(t) * np.array([0.0, 0.0, 1.0]) + math.sin(t) * np.array([u[1], -u[0], 0.0])
    return tuple(float(x) for x in axis)


def hub_distance(rotor: Rotor) -> float:
    """Distance (m) of a rotor's hub from the centre of mass."""
    return math.sqrt(sum(x * x for x in rotor.position))


def at_distance(rotor: Rotor, distance: float) -> Rotor:
    """The rotor with its hub moved along its own direction from the centre of mass to `distance` (m); its axis
    as it was (`with_tilted_axis` derives it again for a rotor given by its tilt)."""
    current = hub_distance(rotor)
    return replace(rotor, position=tuple(float(x) * distance / current for x in rotor.position))


def with_tilted_axis(rotor: Rotor) -> Rotor:
    """The rotor with its axis derived from its tilt about its arm and its position (unchanged without a tilt)."""
    return rotor if rotor.tilt_deg is None else replace(rotor, axis=tilted_axis(rotor.position, rotor.tilt_deg))


def _inertia(check: Validator, values: tuple[float, ...], key: str) -> tuple[tuple[float, float, float], ...]:
    if len(values) == 3:
        matrix = np.diag(values)
    elif len(values) == 9:
        matrix = np.array(values).reshape(3, 3)
    else:
        check.fail(key, f"must be [Ixx, Iyy, Izz] or a full 3×3 list (9 numbers or 3 rows), got {len(values)} "
                        "numbers")
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-15):
        check.fail(key, "must be symmetric (a 3×3 inertia about the centre of mass)")
    matrix = 0.5 * (matrix + matrix.T)
    moments = np.linalg.eigvalsh(matrix)
    if not moments[0] >= MIN_INERTIA:
        check.fail(key, f"is singular or not positive definite (principal moments {moments.round(12).tolist()}); "
                        f"each must be ≥ {MIN_INERTIA:g} kg·m²")
    for i in range(3):
        others = float(moments.sum() - moments[i])
        if moments[i] > others * (1.0 + 1e-12):
            check.fail(key, f"is not a physical body: each principal moment must be at most the sum of the other two "
                            f"({moments[i]:g} > {others:g})")
    return tuple(tuple(float(x) for x in row) for row in matrix)


def _inertia_values(check: Validator, value: object, key: str) -> tuple[float, ...]:
    """The inertia key's numbers, flat (a 3×3 list of rows is accepted as well as 3 or 9 numbers)."""
    if isinstance(value, list) and value and all(isinstance(row, list) for row in value):
        if len(value) != 3:
            check.fail(key, f"a full inertia must have 3 rows of 3 numbers, got {len(value)} rows")
        rows = [check.value(row, f"{key}[{i}]", Field("vector", low=-1e6, high=1e6)) for i, row in enumerate(value)]
        return tuple(x for row in rows for x in row)
    return check.value(value, key, BODY_FIELDS["inertia"])


def _rotor(check: Validator, table: dict, key: str) -> Rotor:
    """One rotor from its merged table (defaults, then the rotor's own keys)."""
    values = check.section(table, f"{key}.", ROTOR_FIELDS)
    position = values["position"]
    if values["axis"] is not None and values["tilt_deg"] is not None:
        check.fail(f"{key}.tilt_deg", "give either axis or tilt_deg, not both")
    if values["tilt_deg"] is not None:
        if arm_direction(position) is None:
            check.fail(f"{key}.tilt_deg", "the rotor is on the z axis, so it has no arm to tilt about; give `axis`")
        axis = tilted_axis(position, values["tilt_deg"])
    else:
        raw = np.array(values["axis"] if values["axis"] is not None else (0.0, 0.0, 1.0))
        norm = float(np.linalg.norm(raw))
        if not norm > 1e-9:
            check.fail(f"{key}.axis", f"must not be zero (a thrust direction), got {list(values['axis'])}")
        axis = tuple(float(x) for x in raw / norm)
    if values["motor"] == "speed":
        return _speed_rotor(check, table, key, values, position, axis)
    given = [name for name in SPEED_KEYS if name in table]
    if given:
        check.fail(f"{key}.{given[0]}", 'is a key of the rotor-speed model: add motor = "speed" (or leave it out)')
    if not values["thrust_min"] < values["thrust_max"]:
        check.fail(f"{key}.thrust_min", f"{values['thrust_min']!r} N must be below thrust_max "
                                        f"({values['thrust_max']!r} N)")
    return Rotor(position=position, axis=axis, spin=values["spin"], thrust_min=values["thrust_min"],
                 thrust_max=values["thrust_max"], torque_ratio=values["torque_ratio"],
                 time_constant=values["time_constant"], tilt_deg=values["tilt_deg"],
                 propeller_radius=values["propeller_radius"])


def _speed_rotor(check: Validator, table: dict, key: str, values: dict, position: tuple[float, float, float],
                 axis: tuple[float, float, float]) -> Rotor:
    """A rotor-speed motor: its coefficients and limits given, thrust limits and torque ratio derived from them (a
    given one that contradicts them is refused)."""
    for name in ("thrust_coefficient", "torque_coefficient", "time_constant_up", "time_constant_down", "speed_max"):
        if values[name] is None:
            check.fail(f"{key}.{name}", f'missing; motor = "speed" needs it ({ROTOR_FIELDS[name].describe()})')
    if "time_constant" in table:
        check.fail(f"{key}.time_constant", 'is the thrust lag\'s; motor = "speed" takes time_constant_up and '
                                           "time_constant_down")
    if not values["speed_min"] < values["speed_max"]:
        check.fail(f"{key}.speed_min", f"{values['speed_min']!r} rad/s must be below speed_max "
                                       f"({values['speed_max']!r} rad/s)")
    k_t = values["thrust_coefficient"]
    derived = {"thrust_min": k_t * values["speed_min"] ** 2, "thrust_max": k_t * values["speed_max"] ** 2,
               "torque_ratio": values["torque_coefficient"] / k_t}
    units = {"thrust_min": "N", "thrust_max": "N", "torque_ratio": "m"}
    formulas = {"thrust_min": "k_T speed_min²", "thrust_max": "k_T speed_max²", "torque_ratio": "k_Q / k_T"}
    for name, value in derived.items():
        if name in table and abs(values[name] - value) > DERIVED_TOLERANCE * max(abs(value), 1e-12):
            check.fail(f"{key}.{name}", f"{values[name]!r} {units[name]} contradicts {formulas[name]} = {value:.6g} "
                                        f"{units[name]}; leave it out (it follows from the motor)")
    if derived["torque_ratio"] > MAX_TORQUE_RATIO:
        check.fail(f"{key}.torque_coefficient", f"gives torque_ratio {derived['torque_ratio']:g} m > "
                                                f"{MAX_TORQUE_RATIO:g} m")
    return Rotor(position=position, axis=axis, spin=values["spin"], thrust_min=derived["thrust_min"],
                 thrust_max=derived["thrust_max"], torque_ratio=derived["torque_ratio"],
                 time_constant=0.5 * (values["time_constant_up"] + values["time_constant_down"]),
                 tilt_deg=values["tilt_deg"], propeller_radius=values["propeller_radius"], motor="speed",
                 thrust_coefficient=k_t, time_constant_up=values["time_constant_up"],
                 time_constant_down=values["time_constant_down"], speed_min=values["speed_min"],
                 speed_max=values["speed_max"], rotor_inertia=values["rotor_inertia"],
                 rotor_drag_coefficient=values["rotor_drag_coefficient"],
                 rolling_moment_coefficient=values["rolling_moment_coefficient"])


def _ring(check: Validator, ring: dict, defaults: dict) -> list[dict]:
    """The [[rotor]] tables a [ring] stands for: `count` rotors evenly spaced on a circle."""
    values = check.section(ring, "ring.", RING_FIELDS)
    spins = values["spin"]
    if not spins:
        check.fail("ring.spin", 'must list at least one spin, e.g. ["ccw", "cw"]')
    for i, spin in enumerate(spins):
        if spin not in SPINS:
            check.fail(f"ring.spin[{i}]", f"must be one of {', '.join(repr(s) for s in SPINS)}, got {spin!r}")
    tilts = values["tilt_deg"] if isinstance(values["tilt_deg"], tuple) else (values["tilt_deg"],)
    if not tilts:
        check.fail("ring.tilt_deg", "must be a number or a non-empty list of numbers")
    tables = []
    count = values["count"]
    for i in range(count):
        angle = math.radians(values["first_angle_deg"] + 360.0 * i / count)
        position = [values["radius"] * math.cos(angle), values["radius"] * math.sin(angle), values["height"]]
        tables.append({**defaults, "position": position, "spin": spins[i % len(spins)],
                       "tilt_deg": tilts[i % len(tilts)]})
    return tables


def parse_airframe(text: str, where: str, default_name: str = "airframe") -> Airframe:
    """Validate airframe TOML `text`; `where` names it in the one-line errors (ScenarioError)."""
    check = Validator(where)
    document = read_toml(text, where, "airframe")
    top = check.section({k: v for k, v in document.items() if k not in TABLES}, "", TOP_FIELDS, tables=TABLES)
    body = check.table(document.get("body"), "body")
    if "body" not in document:
        check.fail("body", "missing; a [body] table with mass and inertia is required")
    unknown = [k for k in body if k not in BODY_FIELDS]
    if unknown:
        check.fail(f"body.{unknown[0]}", f"unknown key (allowed here: {', '.join(BODY_FIELDS)})")
    body_values = check.section({k: v for k, v in body.items() if k != "inertia"}, "body.",
                                {k: f for k, f in BODY_FIELDS.items() if k != "inertia"})
    if "inertia" not in body:
        check.fail("body.inertia", "missing; must be [Ixx, Iyy, Izz] or a full 3×3 list (kg·m²)")
    inertia = _inertia(check, _inertia_values(check, body["inertia"], "body.inertia"), "body.inertia")
    defaults = check.table(document.get("defaults"), "defaults")
    for name in defaults:
        if name not in ROTOR_FIELDS:
            check.fail(f"defaults.{name}", f"unknown key (allowed here: {', '.join(ROTOR_FIELDS)})")
    entries = document.get("rotor")
    ring = document.get("ring")
    if entries is not None and ring is not None:
        check.fail("ring", "give either [ring] or [[rotor]] tables, not both")
    if ring is not None:
        tables = _ring(check, check.table(ring, "ring"), defaults)
        keys = [f"ring rotor {i}" for i in range(1, len(tables) + 1)]
    else:
        if entries is None or entries == []:
            check.fail("rotor", "no rotors: give one [[rotor]] table per rotor (or a [ring])")
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            check.fail("rotor", "must be an array of tables ([[rotor]])")
        if len(entries) > MAX_ROTORS:
            check.fail("rotor", f"{len(entries)} rotors; at most {MAX_ROTORS} are allowed")
        tables = [{**defaults, **entry} for entry in entries]
        keys = [f"rotor[{i}]" for i in range(1, len(tables) + 1)]
    rotors = tuple(_rotor(check, table, key) for table, key in zip(tables, keys, strict=True))
    positions = np.array([r.position for r in rotors])
    for i in range(len(rotors)):
        for j in range(i):
            if np.linalg.norm(positions[i] - positions[j]) < MIN_ROTOR_SEPARATION:
                check.fail(f"{keys[i]}.position", f"is where rotor {j + 1} is: two rotors need two places")
    visual = Visual(**check.section(check.table(document.get("visual"), "visual"), "visual.", VISUAL_FIELDS))
    battery = (0.0, 0.0, 0.0, 1.0)
    if "battery" in document:
        cell = check.section(check.table(document.get("battery"), "battery"), "battery.", BATTERY_FIELDS)
        if not cell["voltage_empty"] < cell["voltage_full"]:
            check.fail("battery.voltage_empty", f"{cell['voltage_empty']!r} V must be below voltage_full "
                                                f"({cell['voltage_full']!r} V)")
        if not any(r.motor == "speed" for r in rotors):
            check.fail("battery", 'a battery limits the rotor speed: it needs rotors with motor = "speed"')
        battery = (cell["capacity_wh"], cell["voltage_full"], cell["voltage_empty"], cell["efficiency"])
    landing = _landing_gear(check, document.get("landing_gear"), rotors, visual)
    return Airframe(name=top["name"] or default_name, mass=body_values["mass"], inertia=inertia, rotors=rotors,
                    description=top["description"], visual=visual, source=where,
                    angular_damping=body_values["angular_damping"], drag_linear=body_values["drag_linear"],
                    drag_quadratic=body_values["drag_quadratic"], ground_effect=body_values["ground_effect"],
                    battery=battery, landing_gear=landing)


def _landing_gear(check: Validator, table: object, rotors: tuple[Rotor, ...], visual: Visual) -> LandingGear:
    """The [landing_gear] table, checked against the vehicle it carries (a one-line error naming the key)."""
    values = check.section(check.table(table, "landing_gear"), "landing_gear.", LANDING_GEAR_FIELDS)
    if values["feet"] is not None and len(values["feet"]) > MAX_FEET:
        check.fail("landing_gear.feet", f"{len(values['feet'])} feet; at most {MAX_FEET} are allowed")
    landing = LandingGear(**values)
    problem = gear_problem(landing, rotors, visual)
    if problem is not None:
        check.fail(f"landing_gear.{problem[0]}", problem[1])
    return landing


def gear_problem(landing: LandingGear, rotors: tuple[Rotor, ...], visual: Visual) -> tuple[str, str] | None:
    """(key of [landing_gear], reason) when the gear cannot carry a vehicle with these rotors (see
    landing_gear.problem); a default gear's feet are the table's foot_radius's doing, so that key is named."""
    positions = np.array([r.position for r in rotors], dtype=float)
    axes = np.array([r.axis for r in rotors], dtype=float)
    radii = np.array([r.propeller_radius for r in rotors], dtype=float)
    resolved = gear_table.resolve(landing, positions, axes, radii, visual.hub_height)
    problem = gear_table.problem(resolved, positions, axes, radii) if resolved is not None else None
    if problem is not None and landing.feet is None and landing.foot_radius is not None:  # default feet
        return "foot_radius", (f"{landing.foot_radius:g} m makes the default gear's feet unfit: "
                               f"{problem[0]}: {problem[1]}")
    return problem


def shipped_airframes() -> dict[str, Path]:
    """Name → path of the airframes shipped in models/airframes/."""
    return {p.stem: p for p in sorted(AIRFRAMES_DIR.glob("*.toml"))}


def resolve_airframe(name_or_path: str, relative_to: Path | None = None) -> Path:
    """A shipped airframe's name, or a path (relative to `relative_to`, the folder of the file that names it, when
    given). ScenarioError when neither exists."""
    shipped = shipped_airframes()
    if name_or_path in shipped:
        return shipped[name_or_path]
    path = Path(name_or_path)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    try:
        if path.is_file():
            return path
        exists = path.exists()
    except OSError as error:
        raise ScenarioError(f"{str(path)[:80]}: cannot read: {error.strerror or error}") from None
    if exists:
        raise ScenarioError(f"{name_or_path!r}: no such airframe file ({path} is a folder or a device)")
    relative = "the scenario file" if relative_to is not None and relative_to != Path.cwd() else "the working folder"
    raise ScenarioError(f"{name_or_path!r}: no such airframe file or shipped airframe (shipped: "
                        f"{', '.join(shipped)}; a path is relative to {relative})")


def vehicle_option(name_or_path: str) -> Airframe:
    """The airframe a `--vehicle` option names: a shipped name, or a file relative to the working folder. A missing
    one is a one-line error naming the option; a bad table names its own file and key."""
    try:
        return load_airframe(name_or_path, Path.cwd())
    except ScenarioError as error:
        message = str(error)
        raise ScenarioError(f"--vehicle: {message}" if "no such airframe" in message else message) from None


_CACHE: dict[tuple[str, float, int], Airframe] = {}


def load_airframe(name_or_path: str = DEFAULT_AIRFRAME, relative_to: Path | None = None) -> Airframe:
    """The validated airframe of a shipped name or a file (cached by path and modification time)."""
    path = resolve_airframe(name_or_path, relative_to)
    try:
        stat = path.stat()
        key = (str(path.resolve()), stat.st_mtime, stat.st_size)
        if key in _CACHE:
            return _CACHE[key]
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read: {error}") from None
    airframe = parse_airframe(text, str(path), path.stem)
    _CACHE[key] = airframe
    return airframe

