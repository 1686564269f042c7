"""Can the vehicle still produce a wrench with faulty rotors? A linear program (scipy's HiGHS): the largest margin
s (N) such that some delivered thrusts u satisfy B u = W and Λᵢ T_min + s ≤ uᵢ ≤ Λᵢ T_max − s. The wrench is
attainable iff s ≥ 0 (up to a round-off tolerance), whatever the allocator; a fault with s < 0 is one no allocator
could survive at that wrench. For the square B of a hexarotor the solution is u = B⁻¹W (the LP then checks its
bounds), but the program holds for any number of rotors.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

#: Margins above −TOLERANCE (N) count as attainable (round-off of the LP and of B⁻¹W).
TOLERANCE = 1e-9
#: The cap (N) on the margin that keeps the program bounded; reached only when no thrust bound applies.
UNBOUNDED = 1e6


@dataclass(frozen=True)
class Feasibility:
    """Whether `wrench` is attainable, with the thrust margin (N; negative: by how much it is not)."""

    feasible: bool
    margin_n: float


def thrust_margin(allocation_matrix: np.ndarray, wrench: np.ndarray, effectiveness: np.ndarray,
                  thrust_min: np.ndarray, thrust_max: np.ndarray) -> Feasibility:
    """The LP above for B (6 × n), W (6), Λ (n) and the commanded-thrust range [T_min, T_max] (n, N; ∓inf for
    unlimited rotors). A lost rotor (Λ = 0) delivers exactly 0: where the wrench needs it, the margin is how far
    from 0 it would have to deliver (negative); where the others manage alone (a redundant vehicle), the margin is
    theirs. It is inf when no bound applies (every rotor unlimited and working)."""
    result = _margin(allocation_matrix, wrench, effectiveness, thrust_min, thrust_max, fix_lost=False)
    lost = np.asarray(effectiveness) == 0.0
    if result.feasible and lost.any():
        return _margin(allocation_matrix, wrench, effectiveness, thrust_min, thrust_max, fix_lost=True)
    return result


def _margin(allocation_matrix: np.ndarray, wrench: np.ndarray, effectiveness: np.ndarray, thrust_min: np.ndarray,
            thrust_max: np.ndarray, fix_lost: bool) -> Feasibility:
    """The LP with each lost rotor's thrust in [0, 0] and part of the margin (`fix_lost` False: the margin is then
    at most 0), or fixed at 0 and left out of it (`fix_lost` True: the others' margin)."""
    b = np.asarray(allocation_matrix, dtype=np.float64)
    n = b.shape[1]
    effectiveness = np.asarray(effectiveness, dtype=np.float64)
    with np.errstate(invalid="ignore"):  # 0 · inf: a lost unlimited rotor, handled by the where
        lower = np.where(effectiveness == 0.0, 0.0, effectiveness * np.asarray(thrust_min))
        upper = np.where(effectiveness == 0.0, 0.0, effectiveness * np.asarray(thrust_max))
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise s
    a_eq = np.hstack([b, np.zeros((b.shape[0], 1))])
    rows, bounds = [], []
    lost = (effectiveness == 0.0) & fix_lost  # fixed at 0 by its variable's bounds, not part of the margin
    for i in range(n):
        if lost[i]:
            continue
        if np.isfinite(lower[i]):
            lower_row = np.zeros(n + 1)
            lower_row[i], lower_row[-1] = -1.0, 1.0  # s − uᵢ ≤ −lowerᵢ
            rows.append(lower_row)
            bounds.append(-lower[i])
        if np.isfinite(upper[i]):
            upper_row = np.zeros(n + 1)
            upper_row[i], upper_row[-1] = 1.0, 1.0  # uᵢ + s ≤ upperᵢ
            rows.append(upper_row)
            bounds.append(upper[i])
    # s is bounded above by the thrust range, so the program is bounded unless every rotor is unlimited.
    result = linprog(cost, A_ub=np.array(rows) if rows else None, b_ub=np.array(bounds) if rows else None,
                     A_eq=a_eq, b_eq=np.asarray(wrench),
                     bounds=[(0.0, 0.0) if lost[i] else (None, None) for i in range(n)] + [(None, UNBOUNDED)],
                     method="highs")
    if result.status == 2:  # infeasible even with any margin: B u = W has no solution (rank-deficient B)
        return Feasibility(False, -np.inf)
    if not result.success:
        raise RuntimeError(f"feasibility LP failed: {result.message}")
    margin = float(-result.fun)
    return Feasibility(margin >= -TOLERANCE, math.inf if margin >= UNBOUNDED else margin)


@dataclass(frozen=True)
class RotorLossHover:
    """Static hover of the vehicle that has lost `rotor` (1-based), Λ = 0 for it and 1 for the others.

    Holding position with zero moment needs the five remaining thrusts u to meet six equations B₋ᵢ u = [m g f; 0],
    f = Rᵀe₃ the world's up in the body frame: possible only for the force directions f on the great circle where
    [f; 0] lies in the column space of B₋ᵢ (nᵀ[f; 0] = 0, n its left null vector). Along that circle u is unique.
    On the alternating-tilt hexarotor one rotor (`idle_rotors`, the opposite one) is then at exactly zero thrust
    at every attitude: hover is possible only on the boundary (`margin_n` = 0), with that rotor off and the other
    four at `working_margin_n` from their limits at the best roll and pitch (`roll_deg`, `pitch_deg`, ZYX; yaw
    free). Giving up yaw instead, at level: five equations (force, roll and pitch moment) for five thrusts, with
    `level_margin_n` and the yaw moment `level_yaw_moment_nm` then left over (the vehicle spins up: this model has
    no aerodynamic yaw damping).
    """

    rotor: int
    feasible: bool
    roll_deg: float
    pitch_deg: float
    margin_n: float
    idle_rotors: tuple[int, ...]
    working_margin_n: float
    level_margin_n: float
    level_yaw_moment_nm: float


def _distances(thrust: np.ndarray, thrust_min: np.ndarray, thrust_max: np.ndarray) -> np.ndarray:
    return np.minimum(thrust - thrust_min, thrust_max - thrust)


def rotor_loss_hover(allocation_matrix: np.ndarray, weight_n: float, thrust_min: np.ndarray,
                     thrust_max: np.ndarray, steps: int = 3600) -> list[RotorLossHover]:
    """`RotorLossHover` for each single-rotor loss: B (6×6), the weight m g (N), the thrust range (6, N); the great
    circle is searched in `steps` equal angles (0.1° by default), tilts below 90°."""
    b = np.asarray(allocation_matrix, dtype=np.float64)
    report = []
    for lost in range(6):
        kept = [i for i in range(6) if i != lost]
        columns = b[:, kept]
        low, high = np.asarray(thrust_min)[kept], np.asarray(thrust_max)[kept]
        normal = np.linalg.svd(columns)[0][:, -1]  # left null vector: nᵀ B₋ᵢ = 0
        force_normal = normal[:3] / np.linalg.norm(normal[:3])
        a = np.cross(force_normal, [1.0, 0.0, 0.0] if abs(force_normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        c = np.cross(force_normal, a)
        angles = np.linspace(0.0, 2.0 * math.pi, steps, endpoint=False)
        ups = np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * c
        ups = ups[ups[:, 2] > 0.0]
        wrenches = np.hstack([weight_n * ups, np.zeros((len(ups), 3))])
        thrusts = np.linalg.lstsq(columns, wrenches.T, rcond=None)[0].T  # (angles, 5)
        idle = np.all(np.abs(thrusts) <= 1e-9 * weight_n, axis=0)
        distances = _distances(thrusts, low, high)
        margins = distances.min(axis=1)
        working = np.where(idle, np.inf, distances).min(axis=1)
        score = np.where(margins >= -TOLERANCE, working, margins - 1e6)  # feasible first, then the working margin
        best = int(np.argmax(score))
        up = ups[best]
        level = np.linalg.solve(columns[:5], np.array([0.0, 0.0, weight_n, 0.0, 0.0]))
        report.append(RotorLossHover(
            lost + 1, bool(margins[best] >= -TOLERANCE), math.degrees(math.atan2(up[1], up[2])),
            math.degrees(-math.asin(max(-1.0, min(1.0, up[0])))), float(margins[best]),
            tuple(kept[i] + 1 for i in np.flatnonzero(idle)), float(working[best]),
            float(_distances(level, low, high).min()), float(columns[5] @ level)))
    return report


@dataclass(frozen=True)
class LevelHoverAfterLoss:
    """Level hover (zero moment, yaw included) of the vehicle that has lost `rotor` (1-based) entirely: attainable
    or not, with the others' thrust margin (N)."""

    rotor: int
    feasible: bool
    margin_n: float


def level_hover_after_loss(allocation_matrix: np.ndarray, weight_n: float, thrust_min: np.ndarray,
                           thrust_max: np.ndarray) -> list[LevelHoverAfterLoss]:
    """For each rotor, whether the others hold level hover [0, 0, m g, 0, 0, 0] alone: for a redundant vehicle
    (N > 6), the question its redundancy answers."""
    b = np.asarray(allocation_matrix, dtype=np.float64)
    wrench = np.array([0.0, 0.0, weight_n, 0.0, 0.0, 0.0])
    report = []
    for lost in range(b.shape[1]):
        effectiveness = np.ones(b.shape[1])
        effectiveness[lost] = 0.0
        result = thrust_margin(b, wrench, effectiveness, thrust_min, thrust_max)
        report.append(LevelHoverAfterLoss(lost + 1, result.feasible, result.margin_n))
    return report


def effectiveness_floor(allocation_matrix: np.ndarray, weight_n: float, thrust_min: np.ndarray,
                        thrust_max: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """Per rotor, the smallest effectiveness Λᵢ (the others healthy) at which level hover stays attainable, by
    bisection on the LP (`tolerance` in Λ): for six rotors (B⁻¹W_hover)ᵢ / T_max, for a redundant vehicle often 0
    (the others can hover without it). 1 when even the healthy vehicle cannot hover."""
    b = np.asarray(allocation_matrix, dtype=np.float64)
    wrench = np.array([0.0, 0.0, weight_n, 0.0, 0.0, 0.0])
    rotors = b.shape[1]
    floors = np.ones(rotors)

    def feasible(rotor: int, value: float) -> bool:
        effectiveness = np.ones(rotors)
        effectiveness[rotor] = value
        return thrust_margin(b, wrench, effectiveness, thrust_min, thrust_max).feasible

    for rotor in range(rotors):
        if not feasible(rotor, 1.0):
            continue
        if feasible(rotor, 0.0):
            floors[rotor] = 0.0
            continue
        low, high = 0.0, 1.0  # infeasible at low, feasible at high
        while high - low > tolerance:
            middle = 0.5 * (low + high)
            low, high = (low, middle) if feasible(rotor, middle) else (middle, high)
        floors[rotor] = high
    return floors
