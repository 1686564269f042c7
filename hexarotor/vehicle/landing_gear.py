"""The landing gear: the feet a vehicle stands on, the only part of it that touches the floor, and the impact it
survives.

An airframe's `[landing_gear]` table (models/README.md) gives the feet (sphere centres, m, body frame, from the
centre of mass) and their radius, or leaves them to a default from the vehicle's size; and the touchdown it
survives: the speed of the lowest foot into the floor and the tilt of the body (the angle between body z and world
z). Body frame: x forward, y left, z up. The builder makes each foot a sphere that collides with the floor and
nothing else; the engine's ground stage (hexarotor.physics.ground) watches touchdowns, crashes and landings.
"""

import math
from dataclasses import dataclass

import numpy as np

#: Feet of the default gear: four, between the arms of an X (at 45° + k·90° from body x).
DEFAULT_FEET = 4
#: The default gear's size in arm lengths L (the largest horizontal distance of a hub from the centre of mass):
#: feet at 0.6 L from the z axis, at least 0.4 L below the centre of mass and 0.05 L below the lowest point of any
#: propeller disc or of the hub, and deeper where a propeller would strike the floor at a smaller tilt than the
#: vehicle tips over (the depth where the two angles meet: tilted rotors hang low); foot radius 0.05 L.
DEFAULT_SPREAD, DEFAULT_DROP, DEFAULT_CLEARANCE, DEFAULT_FOOT = 0.6, 0.4, 0.05, 0.05
#: The deepest default gear, in arm lengths.
MAX_DEFAULT_DROP = 2.0
#: The default survivable touchdown speed (m/s): a drop from 0.2 m. Small multirotors' gear is built for sink rates
#: of about 1–3 m/s.
DEFAULT_IMPACT_SPEED = 2.0
#: The default survivable tilt is the smaller of the gear's static tip-over angle (the centre of mass above the
#: line through two neighbouring feet) and its propeller-strike angle (a propeller disc reaching the floor while
#: the feet touch it), at most this (deg).
MAX_DEFAULT_TILT_DEG = 45.0
#: Directions of tilt searched for the propeller-strike angle.
STRIKE_DIRECTIONS = 180
MAX_FEET = 16


@dataclass(frozen=True)
class LandingGear:
    """An airframe's `[landing_gear]` as its table gives it: `feet` (m, body frame; None: the default gear of the
    vehicle's size; empty: no gear, the vehicle flies through the floor), `foot_radius` (m; None: default),
    `impact_speed_max` (m/s), `impact_tilt_max_deg` (None: the gear's tip-over angle)."""

    feet: tuple[tuple[float, float, float], ...] | None = None
    foot_radius: float | None = None
    impact_speed_max: float = DEFAULT_IMPACT_SPEED
    impact_tilt_max_deg: float | None = None


@dataclass(frozen=True)
class Gear:
    """The landing gear resolved for a vehicle: feet (F×3, m, body frame), foot radius (m), the survivable
    touchdown speed (m/s) and tilt (rad)."""

    feet: np.ndarray
    foot_radius: float
    impact_speed_max: float
    impact_tilt_max: float

    @property
    def count(self) -> int:
        """F, the number of feet."""
        return int(self.feet.shape[0])

    def standing_height(self) -> float:
        """Height (m) of the centre of mass over the floor when the vehicle stands level on its feet, touching."""
        return float(-np.min(self.feet[:, 2]) + self.foot_radius)

    def reach(self) -> float:
        """The farthest a foot's surface is from the centre of mass (m): in any attitude no foot is lower."""
        return float(np.max(np.linalg.norm(self.feet, axis=1)) + self.foot_radius)


def arm_length(positions: np.ndarray) -> float:
    """L: the largest horizontal distance of a hub from the centre of mass (m)."""
    return float(np.max(np.hypot(positions[:, 0], positions[:, 1])))


def lowest_point(positions: np.ndarray, axes: np.ndarray, radii: np.ndarray, hub_height: float) -> float:
    """z (m, body frame) of the lowest point of the drawn vehicle: the propeller discs (radius R about each hub, in
    the plane normal to its axis: lowest at z − R √(1 − a_z²)) and the hub cylinder (its half height below)."""
    discs = positions[:, 2] - radii * np.sqrt(np.clip(1.0 - axes[:, 2] ** 2, 0.0, 1.0))
    return float(min(np.min(discs), -0.5 * hub_height))


def default_feet(positions: np.ndarray, axes: np.ndarray, radii: np.ndarray,
                 hub_height: float) -> tuple[np.ndarray, float]:
    """The default gear of a vehicle of this size: DEFAULT_FEET feet and their radius (see DEFAULT_SPREAD)."""
    length = arm_length(positions)
    if length <= 0.0:  # every hub on the z axis: size the gear by the hubs' distance instead
        length = float(np.max(np.linalg.norm(positions, axis=1))) or 0.1
    radius = DEFAULT_FOOT * length
    angles = math.pi / 4.0 + np.arange(DEFAULT_FEET) * 2.0 * math.pi / DEFAULT_FEET
    spread = DEFAULT_SPREAD * length

    def feet_at(drop: float) -> np.ndarray:
        return np.column_stack([spread * np.cos(angles), spread * np.sin(angles), np.full(DEFAULT_FEET, -drop)])

    def balance(drop: float) -> float:  # rises with the drop: the strike angle grows, the tip-over angle falls
        feet = feet_at(drop)
        return strike_angle(feet, radius, positions, axes, radii) - tip_over_angle(feet, radius)

    low = max(DEFAULT_DROP * length, -lowest_point(positions, axes, radii, hub_height) + DEFAULT_CLEARANCE * length)
    high = max(MAX_DEFAULT_DROP * length, low)
    if balance(low) < 0.0:
        for _ in range(20):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if balance(middle) < 0.0 else (low, middle)
        low = high
    return feet_at(low), radius


def support_distance(feet: np.ndarray) -> float:
    """The distance (m) of the centre of mass's vertical from the nearest edge of the feet's support polygon (the
    convex hull of their horizontal positions): > 0 inside, ≤ 0 on or outside it (the vehicle would tip over)."""
    points = feet[:, :2]
    hull = _convex_hull(points)
    if len(hull) < 3:
        return 0.0
    distance = math.inf
    for k in range(len(hull)):
        a, b = hull[k], hull[(k + 1) % len(hull)]
        edge = b - a
        # counter-clockwise hull: the inside is to the left of each edge
        distance = min(distance, float((edge[0] * (0.0 - a[1]) - edge[1] * (0.0 - a[0])) / np.hypot(*edge)))
    return distance


def tip_over_angle(feet: np.ndarray, foot_radius: float) -> float:
    """The tilt (rad) at which the centre of mass passes over the nearest edge of the support polygon: the
    vehicle, standing on two feet, would fall over beyond it. atan(d / h), d the distance to that edge, h the
    height of the centre of mass over the floor."""
    height = float(-np.min(feet[:, 2]) + foot_radius)
    return math.atan2(max(support_distance(feet), 0.0), height)


def strike_angle(feet: np.ndarray, foot_radius: float, positions: np.ndarray, axes: np.ndarray,
                 radii: np.ndarray) -> float:
    """The smallest tilt (rad) at which, with its lowest foot on the floor, some propeller disc (radius R about its
    hub, normal to its axis) reaches the floor: over STRIKE_DIRECTIONS directions of tilt at once, by bisection.
    π/2 when none does below 90°."""
    directions = np.linspace(0.0, 2.0 * math.pi, STRIKE_DIRECTIONS, endpoint=False)
    kx, ky = np.cos(directions), np.sin(directions)

    def strikes(tilt: np.ndarray) -> np.ndarray:
        # the world z of each body axis after a tilt about the horizontal axis (cos d, sin d, 0)
        s, c = np.sin(tilt), np.cos(tilt)
        row = np.stack([-ky * s, kx * s, c], axis=1)  # (directions, 3)
        floor = np.min(row @ feet.T, axis=1) - foot_radius
        axis_z = row @ axes.T
        discs = row @ positions.T - radii * np.sqrt(np.clip(1.0 - axis_z ** 2, 0.0, 1.0))
        return np.min(discs, axis=1) < floor

    if np.any(strikes(np.zeros(STRIKE_DIRECTIONS))):
        return 0.0
    low, high = np.zeros(STRIKE_DIRECTIONS), np.full(STRIKE_DIRECTIONS, 0.5 * math.pi)
    struck = strikes(high)
    if not np.any(struck):
        return 0.5 * math.pi
    low, high = low[struck], high[struck]
    kx, ky = kx[struck], ky[struck]
    for _ in range(30):
        middle = 0.5 * (low + high)
        hit = strikes(middle)
        high = np.where(hit, middle, high)
        low = np.where(hit, low, middle)
    return float(np.min(high))


_RESOLVED: dict[tuple, Gear | None] = {}


def resolve(gear: LandingGear, positions: np.ndarray, axes: np.ndarray, radii: np.ndarray,
            hub_height: float) -> Gear | None:
    """The gear of a vehicle with these hubs (N×3), thrust axes (N×3) and propeller radii (N), m, body frame; None
    when the table says it has none (`feet = []`). (Remembered: the default gear's depth takes ≈0.1 s to find.)"""
    key = (gear, np.asarray(positions, dtype=float).tobytes(), np.asarray(axes, dtype=float).tobytes(),
           np.asarray(radii, dtype=float).tobytes(), float(hub_height))
    if key not in _RESOLVED:
        _RESOLVED[key] = _resolve(gear, np.asarray(positions, dtype=float), np.asarray(axes, dtype=float),
                                  np.asarray(radii, dtype=float), float(hub_height))
    return _RESOLVED[key]


def _resolve(gear: LandingGear, positions: np.ndarray, axes: np.ndarray, radii: np.ndarray,
             hub_height: float) -> Gear | None:
    if gear.feet is not None and len(gear.feet) == 0:
        return None
    if gear.feet is None:
        feet, radius = default_feet(positions, axes, radii, hub_height)
    else:
        feet, radius = np.array(gear.feet, dtype=float), None
    radius = gear.foot_radius if gear.foot_radius is not None else (
        radius if radius is not None else DEFAULT_FOOT * max(arm_length(positions), 0.1))
    tilt = (math.radians(gear.impact_tilt_max_deg) if gear.impact_tilt_max_deg is not None
            else min(tip_over_angle(feet, radius), strike_angle(feet, radius, positions, axes, radii),
                     math.radians(MAX_DEFAULT_TILT_DEG)))
    return Gear(feet=feet, foot_radius=float(radius), impact_speed_max=float(gear.impact_speed_max),
                impact_tilt_max=float(tilt))


def problem(gear: Gear, positions: np.ndarray, axes: np.ndarray, radii: np.ndarray) -> tuple[str, str] | None:
    """(key, reason) when the gear cannot carry the vehicle (hubs N×3 m, thrust axes N×3, propeller radii N m): a
    foot not below the centre of mass or outside the vehicle (farther from the centre of mass than its rotors
    reach), fewer than three feet off one line, the centre of mass not above the feet's support polygon, or a
    propeller disc as low as the feet when the vehicle stands level (it would stand on its propellers). None when
    it can."""
    extent = float(np.max(np.linalg.norm(positions, axis=1) + radii))
    for i, foot in enumerate(gear.feet):
        if not foot[2] < 0.0:
            return f"feet[{i}]", f"{_metres(foot)} m is not below the centre of mass (z must be < 0)"
        distance = float(np.linalg.norm(foot)) + gear.foot_radius
        if distance > extent:
            return (f"feet[{i}]", f"{_metres(foot)} m is outside the vehicle: {distance:.4g} m from the centre "
                                  f"of mass, farther than its rotors reach ({extent:.4g} m)")
    if gear.count < 3:
        return "feet", f"{gear.count} foot/feet: a vehicle needs at least three to stand on (or feet = [] for none)"
    if not support_distance(gear.feet) > 1e-9:
        return "feet", ("the centre of mass is not above the polygon the feet stand on (seen from above): the "
                        "vehicle would tip over")
    soles = float(np.min(gear.feet[:, 2])) - gear.foot_radius
    discs = positions[:, 2] - radii * np.sqrt(np.clip(1.0 - axes[:, 2] ** 2, 0.0, 1.0))
    lowest = int(np.argmin(discs))
    if not discs[lowest] > soles:
        return "feet", (f"rotor {lowest + 1}'s propeller disc reaches {-discs[lowest]:.4g} m below the centre of "
                        f"mass, the feet only {-soles:.4g} m: standing level, the vehicle would stand on its "
                        "propellers; give deeper feet")
    return None


def _metres(point: np.ndarray) -> str:
    """A point (m) for a message, to 4 significant figures."""
    return "[" + ", ".join(f"{float(x):.4g}" for x in point) + "]"


def _convex_hull(points: np.ndarray) -> list[np.ndarray]:
    """The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain); collinear points dropped."""
    ordered = sorted({(float(x), float(y)) for x, y in points})
    if len(ordered) < 3:
        return [np.array(p) for p in ordered]

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    for p in ordered:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    upper: list[tuple] = []
    for p in reversed(ordered):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return [np.array(p) for p in lower[:-1] + upper[:-1]]
