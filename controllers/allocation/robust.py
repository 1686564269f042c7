"""Robust adaptive allocation: the thesis's direct law λ = (B⁻¹ + Θ̂) W_des with the modifications that keep Θ̂
bounded when the proof's assumptions fail (noise, saturation, motor lag), each selectable and combinable:

    Θ̂̇ᵢ = Proj( δ (Bᵀξ)ᵢ W_desᵀ − σ Θ̂ᵢ − δ μ |ξ| Θ̂ᵢ )      row i = rotor i

- σ-modification (leakage, σ in 1/s): Θ̂ forgets towards 0 with time constant 1/σ (Ioannou & Kokotović 1983).
- e-modification (μ): leakage scaled by the tracking signal |ξ|, so it vanishes as the error does (Narendra &
  Annaswamy 1987).
- Projection (Lavretsky–Gibson–Annaswamy operator, tolerance ε = 0.1) of each row onto a ball that holds every
  ideal row θ*ᵢ = (1/Λᵢ − 1) rowᵢ(B⁻¹) with Λᵢ ∈ [Λ_min, 1]: centre (c/2) rowᵢ(B⁻¹), radius (c/2) |rowᵢ(B⁻¹)| √(1+ε),
  c = 1/Λ_min − 1. It keeps V non-increasing (the Λ-weighted proof holds row by row) and Θ̂ inside the ball.
- Dead zone: no adaptation while |ξ| < ε_ξ (the noise floor).
- Saturation-aware (conditional integration, Åström & Rundqwist 1989): row i does not integrate while rotor i's
  command is at a thrust limit and the update would push it further out — the wrench it cannot deliver is not
  blamed on Θ̂.
- Fallback: once one rotor has been at a limit for `fallback_fraction` of the recent time (an exponential average
  with time constant `fallback_time`), the demand is more than that rotor has, and adaptation stops. What it does
  to Θ̂ is `fallback_action`: "zero" sets Θ̂ = 0, so the nominal allocation flies on (what the fault campaign
  showed to be survivable); "freeze" keeps Θ̂; "keep_weak" keeps only the rows of the rotors that are within
  their limits and that Θ̂ has found weak (Λ̂ below `fallback_keep_below`): the compensation a loss of
  effectiveness calls for, θ*ᵢ = (1/Λᵢ − 1) rowᵢ(B⁻¹), which raises rotor i's own command. The rows of the
  rotors held at a limit, and of those it sees as healthy, are set to 0: what they hold is the law's
  redistribution around the rotor that cannot deliver. Adaptation resumes once every rotor's recent fraction has
  fallen below `resume_fraction` (from the Θ̂ the fallback left), or never when `resume_fraction` < 0. Resuming
  matters because a start-up transient can hold rotors at their limits too.

The gradient is never normalised: that would break the cancellation in V̇ (docs/equations.md).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..kernel import section
from .adaptive import adaptive_energy
from .base import GAIN, GAIN_ROW, INVERSE, MATRIX, GainAdaptiveAllocator, KernelAllocator

#: The projection operator's tolerance ε: the operator starts acting at 1/√(1+ε) of the ball's radius.
PROJECTION_TOLERANCE = 0.1
#: The parameter row: the adaptive laws' (B, B⁺, diag(B⁺B), δ), then the settings, the thrust limits (N each), the
#: projection radius per rotor (N) and, kept in the row's tail (the engine rewrites it at every start), a recent
#: saturated fraction per rotor (N).
ROW = GAIN_ROW.then("settings", "thrust_min", "thrust_max", "radius", "saturated")
SETTINGS, THRUST_MIN, THRUST_MAX, RADIUS, SATURATED = (ROW.index(name) for name in
                                                       ("settings", "thrust_min", "thrust_max", "radius", "saturated"))
# Entries of the settings section; FALLEN_BACK is the fallback's latch (state, rewritten at every start).
(LEAKAGE, E_MODIFICATION, DEAD_ZONE, SATURATION_AWARE, PROJECTION_SPAN, FALLBACK_FRACTION, FALLBACK_TIME,
 FALLEN_BACK, RESUME_FRACTION, FALLBACK_ACTION, KEEP_BELOW) = range(11)
# `fallback_action` codes in the parameter row, and the names that select them.
ZERO, FREEZE, KEEP_WEAK = 0.0, 1.0, 2.0
FALLBACK_ACTIONS = {"zero": ZERO, "freeze": FREEZE, "keep_weak": KEEP_WEAK}


@dataclass(frozen=True)
class RobustModifications:
    """Which modifications act, and how strongly (all off: the thesis's law).

    leakage: σ (1/s); e_modification: μ (N², multiplies δ|ξ|); projection_min_effectiveness: Λ_min in (0, 1)
    (0 = no projection); dead_zone: ε_ξ (units of ξ); saturation_aware: conditional integration at the limits.
    """

    leakage: float = 0.0
    e_modification: float = 0.0
    projection_min_effectiveness: float = 0.0
    dead_zone: float = 0.0
    saturation_aware: bool = False
    fallback_fraction: float = 0.0
    fallback_time: float = 0.2
    resume_fraction: float = -1.0
    fallback_action: str = "zero"
    fallback_keep_below: float = 0.93

    def __post_init__(self) -> None:
        for name in ("leakage", "e_modification", "dead_zone"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number ≥ 0, got {value!r}")
        if not 0.0 <= self.fallback_keep_below <= 1.0:
            raise ValueError(f"fallback_keep_below must be in [0, 1], got {self.fallback_keep_below!r}")
        if self.fallback_action not in FALLBACK_ACTIONS:
            raise ValueError(f"fallback_action must be one of {', '.join(FALLBACK_ACTIONS)}, got "
                             f"{self.fallback_action!r}")
        if not 0.0 <= self.projection_min_effectiveness < 1.0:
            raise ValueError(f"projection_min_effectiveness must be in [0, 1), got "
                             f"{self.projection_min_effectiveness!r}")


@njit(cache=True, _nrt=False)
def robust_kernel(
    wrench_desired: np.ndarray, adaptation_signal: np.ndarray, dt: float, p: np.ndarray, state: np.ndarray,
    effectiveness: np.ndarray, measured: np.ndarray, thrust_out: np.ndarray, estimate_out: np.ndarray,
) -> None:
    """The allocation stage kernel. p: `ROW`; state = Θ̂ (N×6, row-major). Writes λ and Λ̂ of the current Θ̂, then
    advances Θ̂ by dt (explicit Euler, then the projection's hard bound)."""
    n = thrust_out.shape[0]
    matrix, inverse, leverage = section(p, MATRIX), section(p, INVERSE), section(p, 2)
    q = section(p, SETTINGS)
    low, high, radii, saturated = section(p, THRUST_MIN), section(p, THRUST_MAX), section(p, RADIUS), \
        section(p, SATURATED)
    rate = section(p, GAIN)[0] * dt
    xi_norm = 0.0
    for j in range(6):
        xi_norm += adaptation_signal[j] * adaptation_signal[j]
    xi_norm = math.sqrt(xi_norm)
    for i in range(n):
        acc = 0.0
        diagonal = 0.0
        for j in range(6):
            acc += (inverse[6 * i + j] + state[6 * i + j]) * wrench_desired[j]
            diagonal += (inverse[6 * i + j] + state[6 * i + j]) * matrix[n * j + i]
        thrust_out[i] = acc
        estimate_out[i] = leverage[i] / diagonal
    if q[FALLBACK_FRACTION] > 0.0:
        quiet = True
        held = False
        for i in range(n):
            at_limit = 0.0 if low[i] < thrust_out[i] < high[i] else 1.0
            saturated[i] += min(dt / q[FALLBACK_TIME], 1.0) * (at_limit - saturated[i])
            if saturated[i] > q[FALLBACK_FRACTION]:
                held = True
            if saturated[i] > q[RESUME_FRACTION]:
                quiet = False
        if held and q[FALLEN_BACK] == 0.0:
            q[FALLEN_BACK] = 1.0  # one rotor held at its limit: the fault asks for more than it has
            if q[FALLBACK_ACTION] != FREEZE:
                for i in range(n):
                    keep = (q[FALLBACK_ACTION] == KEEP_WEAK and saturated[i] <= q[FALLBACK_FRACTION]
                            and estimate_out[i] < q[KEEP_BELOW])
                    if not keep:
                        for k in range(6):
                            state[6 * i + k] = 0.0
        if quiet and q[FALLEN_BACK] > 0.0:
            q[FALLEN_BACK] = 0.0  # every rotor has long been within its limits: adapt again
    if q[FALLEN_BACK] > 0.0 or xi_norm < q[DEAD_ZONE]:
        return
    leak = q[LEAKAGE] * dt + rate * q[E_MODIFICATION] * xi_norm
    span = q[PROJECTION_SPAN]
    for i in range(n):
        b_xi = 0.0
        for j in range(6):
            b_xi += matrix[n * j + i] * adaptation_signal[j]
        if q[SATURATION_AWARE] > 0.0 and (
                (thrust_out[i] >= high[i] and b_xi > 0.0)
                or (thrust_out[i] <= low[i] and b_xi < 0.0)):
            continue
        # The step y = rate (Bᵀξ)ᵢ W_desᵀ − leak θ̂ᵢ; with d = θ̂ᵢ − centre, the projection removes f (y·d) d/|d|²
        # when f = ((1+ε)|d|² − r²)/(ε r²) > 0 and y points outwards.
        radial = 0.0
        if span > 0.0:
            radius = radii[i]
            distance2 = 0.0
            outward = 0.0
            for j in range(6):
                d = state[6 * i + j] - 0.5 * span * inverse[6 * i + j]
                y = rate * b_xi * wrench_desired[j] - leak * state[6 * i + j]
                distance2 += d * d
                outward += y * d
            f = ((1.0 + PROJECTION_TOLERANCE) * distance2 - radius * radius) / (PROJECTION_TOLERANCE * radius * radius)
            if f > 0.0 and outward > 0.0 and distance2 > 0.0:
                radial = min(f, 1.0) * outward / distance2
        for j in range(6):
            d = state[6 * i + j] - 0.5 * span * inverse[6 * i + j]
            state[6 * i + j] += (rate * b_xi * wrench_desired[j] - leak * state[6 * i + j]) - radial * d
        if span > 0.0:  # discrete time can step past the boundary: the hard bound |θ̂ᵢ − centre| ≤ r
            radius = radii[i]
            distance2 = 0.0
            for j in range(6):
                d = state[6 * i + j] - 0.5 * span * inverse[6 * i + j]
                distance2 += d * d
            if distance2 > radius * radius:
                shrink = radius / math.sqrt(distance2)
                for j in range(6):
                    centre = 0.5 * span * inverse[6 * i + j]
                    state[6 * i + j] = centre + shrink * (state[6 * i + j] - centre)


class RobustAdaptiveAllocator(KernelAllocator, GainAdaptiveAllocator):
    """The direct adaptive law with `RobustModifications`; its state is Θ̂ (6N), its energy the thesis law's."""

    name = "robust"
    function = robust_kernel
    energy = adaptive_energy

    def __init__(self, allocation_matrix: np.ndarray, gain: float, modifications: RobustModifications,
                 thrust_min: np.ndarray, thrust_max: np.ndarray) -> None:
        GainAdaptiveAllocator.__init__(self, allocation_matrix, gain)
        self.modifications = modifications
        self.thrust_min = np.array(thrust_min, dtype=np.float64)
        self.thrust_max = np.array(thrust_max, dtype=np.float64)
        self._use(self.kernel_parameters(), np.zeros(6 * self.rotor_count))
        self.theta = self.state  # Θ̂, row-major

    def projection_span(self) -> float:
        """c = 1/Λ_min − 1: θ*ᵢ = c' rowᵢ(B⁻¹) with c' ∈ [0, c] (0 when there is no projection)."""
        low = self.modifications.projection_min_effectiveness
        return 1.0 / low - 1.0 if low > 0.0 else 0.0

    def projection_radius(self) -> np.ndarray:
        """The ball's radius per row (N), in Θ̂'s units (1/N or 1/m)."""
        row_norms = np.linalg.norm(self.allocation_inverse, axis=1)
        return 0.5 * self.projection_span() * row_norms * math.sqrt(1.0 + PROJECTION_TOLERANCE)

    def kernel_parameters(self) -> np.ndarray:
        """The packed `ROW`: the adaptive laws' sections; the settings [σ, μ, ε_ξ, saturation_aware, c, fallback
        fraction, its time constant (s), the fallback's latch, the resume fraction, the fallback's action
        (`FALLBACK_ACTIONS`), keep_weak's bound on Λ̂]; T_min, T_max, the projection radius (N each); the recent
        saturated fraction of each rotor (N, the fallback's state)."""
        m = self.modifications
        values = self.row_values()
        values.update(
            settings=[m.leakage, m.e_modification, m.dead_zone, float(m.saturation_aware), self.projection_span(),
                      m.fallback_fraction, m.fallback_time, 0.0, m.resume_fraction,
                      FALLBACK_ACTIONS[m.fallback_action], m.fallback_keep_below],
            thrust_min=self.thrust_min, thrust_max=self.thrust_max, radius=self.projection_radius(),
            saturated=np.zeros(self.rotor_count))
        return ROW.pack(values)
