"""Can the vehicle still produce a wrench with faulty rotors? A linear program (scipy's HiGHS): the largest margin
s (N) such that some delivered thrusts u satisfy B u = W and Λᵢ T_min + s ≤ uᵢ ≤ Λᵢ T_max − s. The wrench is
attainable iff s ≥ 0 (up to a round-off tolerance), whatever the allocator; a fault with s < 0 is one no allocator
could survive at that wrench. For the square B of a hexarotor the solution is u = B⁻¹W (the LP then checks its
bounds), but the program holds for any number of rotors.
"""

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

#: Margins above −TOLERANCE (N) count as attainable (round-off of the LP and of B⁻¹W).
TOLERANCE = 1e-9


@dataclass(frozen=True)
class Feasibility:
    """Whether `wrench` is attainable, with the thrust margin (N; negative: by how much it is not)."""

    feasible: bool
    margin_n: float


def thrust_margin(allocation_matrix: np.ndarray, wrench: np.ndarray, effectiveness: np.ndarray,
                  thrust_min: np.ndarray, thrust_max: np.ndarray) -> Feasibility:
    """The LP above for B (6 × n), W (6), Λ (n) and the commanded-thrust range [T_min, T_max] (n, N; T_max may be
    inf for unlimited rotors)."""
    b = np.asarray(allocation_matrix, dtype=np.float64)
    n = b.shape[1]
    lower = np.asarray(effectiveness) * np.asarray(thrust_min)
    upper = np.asarray(effectiveness) * np.asarray(thrust_max)
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise s
    a_eq = np.hstack([b, np.zeros((b.shape[0], 1))])
    rows, bounds = [], []
    for i in range(n):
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
    result = linprog(cost, A_ub=np.array(rows), b_ub=np.array(bounds), A_eq=a_eq, b_eq=np.asarray(wrench),
                     bounds=[(None, None)] * n + [(None, 1e6)], method="highs")
    if result.status == 2:  # infeasible even with any margin: B u = W has no solution (rank-deficient B)
        return Feasibility(False, -np.inf)
    if not result.success:
        raise RuntimeError(f"feasibility LP failed: {result.message}")
    margin = float(-result.fun)
    return Feasibility(margin >= -TOLERANCE, margin)
