"""The shipped plug-ins, registered with their scenario keys: one `register(...)` each.

Controllers and allocators live in hexarotor.controllers (which never imports the simulator); references and
disturbances in the testbed. The docs' tables (scenarios/README.md) are generated from these declarations.
"""

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from hexarotor.control.attitude_references import (
    AxisRotation,
    EulerAttitude,
    rotation_from_euler_angles,
    rotation_from_quaternion,
)
from hexarotor.control.references import Descent, Sinusoid, Steps, circle, hover
from hexarotor.controllers.allocation import AdaptiveAllocator, NominalAllocator, OracleAllocator
from hexarotor.controllers.allocation.constrained import ConstrainedAllocator, ConstrainedOracleAllocator
from hexarotor.controllers.allocation.diagonal import DiagonalAdaptiveAllocator
from hexarotor.controllers.allocation.fdi import DetectorSettings, FdiAllocator
from hexarotor.controllers.allocation.fdi_relaxed_hover import FdiRelaxedHoverAllocator
from hexarotor.controllers.allocation.prioritized import AIRMODES, PrioritizedAllocator
from hexarotor.controllers.allocation.rls import EstimatorSettings, RlsAllocator
from hexarotor.controllers.allocation.robust import FALLBACK_ACTIONS, RobustAdaptiveAllocator, RobustModifications
from hexarotor.controllers.backstepping import BacksteppingController, BacksteppingGains
from hexarotor.controllers.geometric import GeometricController
from hexarotor.controllers.geometric_cascade import CascadeGains, GeometricCascadeController
from hexarotor.controllers.impedance import ImpedanceController, ImpedanceGains
from hexarotor.controllers.open_loop import OpenLoopController
from hexarotor.controllers.relaxed_hover import POSITION_DAMPING as RELAXED_DAMPING
from hexarotor.controllers.relaxed_hover import POSITION_FREQUENCY as RELAXED_FREQUENCY
from hexarotor.controllers.relaxed_hover import design as design_relaxed_hover
from hexarotor.faults.schedule import Fault
from hexarotor.physics.disturbances import ConstantWrench, NoDisturbance, Wind
from hexarotor.physics.sensors import GaussianSensors, RealisticSensors
from hexarotor.plugins.registry import BuildContext, OptionError, Plugin, register
from hexarotor.scenario.schema import MAX_DURATION, Field


def _radians(values: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


# Controllers -------------------------------------------------------------------------------------------------

#: The largest gain a scenario may give (in its own units: 1/s, N/m, N·m…): far above any multirotor's (the
#: defaults are 0.1–20), below where a law's arithmetic overflows (kx = 1e300 gave inf and NaN commands).
MAX_GAIN = 1e6
GAIN = {"low": 0.0, "low_open": True, "high": MAX_GAIN, "scalar_ok": True}


def _fully_actuated(name: str, context: BuildContext) -> None:
    """OptionError on `type` when the vehicle is flat: this controller asks for lateral force (rank 6)."""
    if context.vehicle.flat:
        raise OptionError("type", f"{name!r} needs a fully actuated vehicle (rank 6) and this one is flat (rank 4: "
                                  "Fz, Mx, My, Mz): use \"geometric_cascade\", the default for flat airframes")


def _backstepping(v: Mapping[str, Any], context: BuildContext) -> BacksteppingController:
    _fully_actuated("backstepping", context)
    gains = BacksteppingGains(v["k1"], v["k2"], v["k3"], v["k4"])
    return BacksteppingController(context.vehicle.mass, context.vehicle.inertia, gains,
                                  v["attitude_cross_term"] == "thesis", context.vehicle.gravity)


GAINS = {
    "k1": Field("vector", default=(2.0,) * 3, doc="position gain K₁ (1/s)", **GAIN),
    "k2": Field("vector", default=(8.0,) * 3, doc="velocity-error gain K₂ (N·s/m)", **GAIN),
    "k3": Field("vector", default=(6.0,) * 3, doc="attitude gain K₃ (1/s)", **GAIN),
    "k4": Field("vector", default=(0.6,) * 3, doc="body-rate-error gain K₄ (N·m·s)", **GAIN),
}
register(Plugin(
    "controller", "backstepping", "the thesis's backstepping position and attitude controller (docs/equations.md)",
    _backstepping,
    {
        **GAINS,
        "attitude_cross_term": Field("string", default="transpose", choices=("transpose", "thesis"),
                                     doc='"thesis" reproduces the erratum T e_η instead of Tᵀe_η'),
    },
))
register(Plugin(
    "controller", "geometric",
    "tracking on SE(3) with the rotation error e_R: no Euler angles, no singularity (docs/equations.md)",
    lambda v, context: _fully_actuated("geometric", context) or GeometricController(
        context.vehicle.mass, context.vehicle.inertia, BacksteppingGains(v["k1"], v["k2"], v["k3"], v["k4"]),
        context.vehicle.gravity),
    GAINS,
))


def _cascade(v: Mapping[str, Any], context: BuildContext) -> GeometricCascadeController:
    gains = CascadeGains(v["kx"], v["kv"], v["k_rotation"], v["k_rate"], v["c1"], v["c2"])
    try:
        return GeometricCascadeController(context.vehicle.mass, context.vehicle.inertia, gains,
                                          context.vehicle.gravity)
    except ValueError as error:
        key = "c1" if "c1 must" in str(error) else "type"
        raise OptionError(key, str(error)) from None


OPTIONAL_GAIN = {"default": None, "low": 0.0, "low_open": True, "high": MAX_GAIN}
register(Plugin(
    "controller", "geometric_cascade",
    "Lee, Leok & McClamroch's cascade on SE(3) for flat vehicles: thrust vector and heading → attitude → "
    "collective thrust and moments (default for flat airframes)",
    _cascade,
    {
        "kx": Field("vector", doc="position gain k_x (N/m); default 9 m (3 rad/s)", scalar_ok=True, **OPTIONAL_GAIN),
        "kv": Field("vector", doc="velocity gain k_v (N·s/m); default 6 m (critically damped)", scalar_ok=True,
                    **OPTIONAL_GAIN),
        "k_rotation": Field("number", unit="N·m", doc="attitude gain k_R; default 225 min Jᵢᵢ (15 rad/s)",
                            **OPTIONAL_GAIN),
        "k_rate": Field("vector", doc="body-rate gain k_Ω (N·m·s); default 1.7 √(k_R Jᵢᵢ) (damping 0.85)",
                        scalar_ok=True, **OPTIONAL_GAIN),
        "c1": Field("number", default=None, low=0.0, high=MAX_GAIN,
                    doc="Lyapunov cross term c₁ (kg/s) of e_x·e_v; default half of Lee et al.'s bound"),
        "c2": Field("number", default=None, low=0.0, high=MAX_GAIN,
                    doc="Lyapunov cross term c₂ of e_R·e_Ω; default half of Lee et al.'s bound"),
    },
))
def _open_loop(v: Mapping[str, Any], context: BuildContext) -> OpenLoopController:
    """The schedule in newtons: `thrusts`, or `rotor_speeds` through k_T ω² (rotor-speed motors only)."""
    vehicle = context.vehicle
    n = vehicle.rotor_count
    if v["thrusts"] is not None and v["rotor_speeds"] is not None:
        raise OptionError("thrusts", "give thrusts (N) or rotor_speeds (rad/s), not both")
    hover = np.clip(vehicle.hover_thrust(), vehicle.thrust_min, vehicle.thrust_max)
    if len(v["times"]) == 0:
        raise OptionError("times", "must list at least one time (s), e.g. [0.0]")
    if v["thrusts"] is None and v["rotor_speeds"] is None:  # neither: the hover thrust, held open loop
        return OpenLoopController(np.zeros(1), hover[None, :], hover)
    key = "thrusts" if v["thrusts"] is not None else "rotor_speeds"
    rows = v[key]
    if len(rows) != len(v["times"]):
        raise OptionError(key, f"needs one row per time: {len(v['times'])} times, {len(rows)} rows")
    for k, row in enumerate(rows):
        if len(row) != n:
            raise OptionError(f"{key}[{k}]", f"must have one value per rotor ({n}), got {len(row)}")
    times = np.asarray(v["times"], dtype=float)
    if times.size and times[0] < 0.0:
        raise OptionError("times", f"must be ≥ 0 s, got {times[0]!r}")
    if not np.all(np.diff(times) > 0.0):
        k = int(np.argmax(np.diff(times) <= 0.0)) + 1
        raise OptionError(f"times[{k}]", f"{float(times[k])!r} s must be after times[{k - 1}] = "
                                         f"{float(times[k - 1])!r} s (times must increase)")
    values = np.asarray(rows, dtype=float).reshape(len(rows), n)
    if key == "rotor_speeds":
        physics = vehicle.rotor_physics
        slow = [i + 1 for i in range(n) if not physics.speed_rotors[i]]
        if slow:
            raise OptionError(key, f'rotor {slow[0]} has no rotor-speed motor (motor = "thrust_lag"): give thrusts')
        values = physics.thrust_coefficient * values**2
    return OpenLoopController(times, values, hover)


register(Plugin(
    "controller", "open_loop",
    "no control law: the rotors follow a schedule (open-loop motor tests, system identification); row k of "
    "`thrusts` or `rotor_speeds` from times[k] on, the hover thrust before times[0] (and without either); takes "
    "no [allocation]",
    _open_loop,
    {
        "times": Field("numbers", default=(0.0,), low=0.0, unit="s", doc="when each row begins (increasing)"),
        "thrusts": Field("rows", default=None, low=-1e6, high=1e6, unit="N",
                         doc="one row of N thrust commands per time"),
        "rotor_speeds": Field("rows", default=None, low=0.0, high=1e5, unit="rad/s",
                              doc='one row of N rotor speeds per time (motor = "speed" rotors)'),
    },
))
register(Plugin(
    "controller", "impedance",
    "the thesis's first attempt (Appendix A.1): spatial impedance (PD) on SE(3), V̇ only negative semi-definite",
    lambda v, context: _fully_actuated("impedance", context) or ImpedanceController(
        context.vehicle.mass, context.vehicle.inertia, ImpedanceGains(v["kp"], v["kd"], v["kr"], v["kw"]),
        v["gravity_compensation"], context.vehicle.gravity),
    {
        "kp": Field("vector", default=(17.0,) * 3, doc="position stiffness K_p (N/m)", **GAIN),
        "kd": Field("vector", default=(12.0,) * 3, doc="velocity damping K_d (N·s/m)", **GAIN),
        "kr": Field("number", default=4.6, low=0.0, low_open=True, high=MAX_GAIN, unit="N·m",
                    doc="rotation stiffness K_R"),
        "kw": Field("vector", default=(0.6,) * 3, doc="body-rate damping K_W (N·m·s)", **GAIN),
        "gravity_compensation": Field("bool", default=True, doc="add m g e₃ to the force (γ = 1)"),
    },
))

# Allocators --------------------------------------------------------------------------------------------------

def _nominal(v: Mapping[str, Any], context: BuildContext) -> NominalAllocator:
    weights = v["rotor_weights"]
    rotors = context.vehicle.rotor_count
    if weights is not None and (len(weights) != rotors or min(weights) <= 0.0):
        raise OptionError("rotor_weights", f"must be {rotors} numbers > 0 (one per rotor), got {list(weights)}")
    return NominalAllocator(context.vehicle.allocation_matrix, None if weights is None else np.array(weights))


register(Plugin(
    "allocation", "nominal", "λ = B⁺ W_des (B⁻¹ for six rotors): exact for a healthy vehicle, blind to faults",
    _nominal,
    {"rotor_weights": Field("numbers", default=None, low=0.0, low_open=True, high=MAX_GAIN,
                            doc="one weight per rotor for the weighted pseudo-inverse (least Σ wᵢλᵢ²: a larger "
                                "weight spares that rotor); no effect with six rotors; default: all equal")},
))
def _prioritized(v: Mapping[str, Any], context: BuildContext) -> PrioritizedAllocator:
    vehicle = context.vehicle
    if not vehicle.thrust_limited:
        raise OptionError("type", "'prioritized' desaturates against the rotors' thrust limits, and this vehicle has "
                                  "none (vehicle.thrust_limits = false)")
    return PrioritizedAllocator(vehicle.allocation_matrix, vehicle.thrust_min, vehicle.thrust_max, v["airmode"])


register(Plugin(
    "allocation", "prioritized",
    "PX4's sequential desaturation: thrust, roll and pitch before yaw under saturation; dependent axes dropped",
    _prioritized,
    {"airmode": Field("string", default="roll_pitch", choices=AIRMODES,
                      doc='"off": thrust only reduced; "roll_pitch": thrust raised too, to keep roll and pitch at '
                          'low thrust; "roll_pitch_yaw": yaw in the first mix')},
))
ADAPTATION_GAIN = Field("number", default=0.1, low=0.0, low_open=True, high=MAX_GAIN,
                        doc="adaptation gain δ; 0.1 suits the realistic vehicle, 0.5–2 need ideal actuators")
register(Plugin(
    "allocation", "adaptive", "the thesis's λ = (B⁺ + Θ̂) W_des with Θ̂̇ = δ Bᵀ ξ W_desᵀ",
    lambda v, context: AdaptiveAllocator(context.vehicle.allocation_matrix, v["gain"]),
    {"gain": ADAPTATION_GAIN},
))
register(Plugin(
    "allocation", "oracle", "λ = (BΛ)⁺ W_des with the true Λ: the best any allocator can do without limits",
    lambda v, context: OracleAllocator(context.vehicle.allocation_matrix),
))

register(Plugin(
    "allocation", "diagonal", "λ = (1 + d̂) ⊙ B⁺W_des with d̂̇ = δ (B⁺W_des) ⊙ (Bᵀξ): N parameters, Λ̂ = 1/(1 + d̂)",
    lambda v, context: DiagonalAdaptiveAllocator(context.vehicle.allocation_matrix, v["gain"]),
    {"gain": ADAPTATION_GAIN},
))

def _robust(v: Mapping[str, Any], context: BuildContext) -> RobustAdaptiveAllocator:
    if v["fallback_fraction"] > 0.0 and v["resume_fraction"] >= v["fallback_fraction"]:
        raise OptionError("resume_fraction", f"{v['resume_fraction']!r} must be below fallback_fraction "
                                             f"({v['fallback_fraction']!r}), or it resumes as soon as it falls back")
    modifications = RobustModifications(v["leakage"], v["e_modification"], v["projection_min_effectiveness"],
                                        v["dead_zone"], v["saturation_aware"], v["fallback_fraction"],
                                        v["fallback_time"], v["resume_fraction"], v["fallback_action"],
                                        v["fallback_keep_below"])
    vehicle = context.vehicle
    return RobustAdaptiveAllocator(vehicle.allocation_matrix, v["gain"], modifications, vehicle.thrust_min,
                                   vehicle.thrust_max)


register(Plugin(
    "allocation", "robust",
    "the thesis's law with σ-, e-modification, projection, dead zone and saturation-aware adaptation "
    "(defaults: the recommended configuration)",
    _robust,
    {
        "gain": ADAPTATION_GAIN,
        "leakage": Field("number", default=0.0, low=0.0, high=MAX_GAIN, unit="1/s",
                         doc="σ-modification: Θ̂ forgets in 1/σ"),
        "e_modification": Field("number", default=20.0, low=0.0, high=MAX_GAIN, unit="N²",
                                doc="μ of the e-modification −δμ‖ξ‖Θ̂"),
        "projection_min_effectiveness": Field(
            "number", default=0.25, low=0.0, high=1.0, high_open=True,
            doc="Λ_min of the projection of each row of Θ̂; 0 = no projection"),
        "dead_zone": Field("number", default=0.0, low=0.0, high=MAX_GAIN, doc="no adaptation while ‖ξ‖ is below this"),
        "saturation_aware": Field("bool", default=True,
                                  doc="a rotor's row stops integrating while its command is held at a limit"),
        "fallback_fraction": Field("number", default=0.5, low=0.0, high=1.0, high_open=True,
                                   doc="once one rotor has been at a limit this fraction of the recent time, the "
                                       "fallback acts (`fallback_action`) and adaptation stops; 0 = never"),
        "fallback_time": Field("number", default=0.2, low=0.0, low_open=True, unit="s",
                               doc="the time constant of that recent fraction"),
        "fallback_action": Field("string", default="keep_weak", choices=tuple(FALLBACK_ACTIONS),
                                 doc="zero: Θ̂ = 0, the nominal allocation flies on; freeze: Θ̂ is kept; keep_weak: "
                                     "only the rows of rotors within their limits with Λ̂ below "
                                     "`fallback_keep_below` are kept (docs/equations.md)"),
        "fallback_keep_below": Field("number", default=0.93, low=0.0, high=1.0,
                                     doc="keep_weak keeps a rotor's row when its Λ̂ read-out is below this"),
        "resume_fraction": Field("number", default=0.02, low=-1.0, high=1.0,
                                 doc="adapt again (from the Θ̂ it left) once every rotor's recent fraction is below "
                                     "this (0.02: within its limits for the last 0.8 s); −1 = never"),
    },
))

PRIORITY = {
    "roll_pitch_weight": Field("number", default=4.0, low=1e-3, high=1e3, unit="1/m",
                               doc="weight of a roll or pitch moment error against a force error (N)"),
    "yaw_weight": Field("number", default=0.4, low=1e-3, high=1e3, unit="1/m",
                        doc="weight of a yaw moment error; the smallest, so yaw is given up first"),
}


def _weights(v: Mapping[str, Any]) -> tuple[float, ...]:
    return (1.0, 1.0, 1.0, v["roll_pitch_weight"], v["roll_pitch_weight"], v["yaw_weight"])


def _constrained(kind: type) -> Any:
    def build(v: Mapping[str, Any], context: BuildContext) -> ConstrainedAllocator:
        vehicle = context.vehicle
        return kind(vehicle.allocation_matrix, _weights(v), vehicle.thrust_min, vehicle.thrust_max)

    return build


register(Plugin(
    "allocation", "constrained",
    "λ = argmin ‖S(Bλ − W_des)‖² within the thrust limits: the nominal inverse where it fits, else force and "
    "roll/pitch before yaw",
    _constrained(ConstrainedAllocator), PRIORITY,
))
register(Plugin(
    "allocation", "constrained_oracle", "the constrained allocation with the true Λ: the best within the limits",
    _constrained(ConstrainedOracleAllocator), PRIORITY,
))

FILTER_TIME = Field("number", default=0.05, low=0.0, low_open=True, unit="s",
                    doc="τ of the filter that differentiates the measured velocities")
WARM_UP = Field("number", default=0.25, low=0.0, unit="s", doc="no estimation while the filters settle")


def _filters_resolved(v: Mapping[str, Any], context: BuildContext, keys: tuple[str, ...]) -> None:
    """Time constants the control rate can resolve: at least two control periods."""
    for key in keys:
        if v[key] < 2.0 * context.control_period:
            raise OptionError(key, f"{v[key]:g} s is shorter than two control periods "
                                   f"({2.0 * context.control_period:g} s)")


def _observed_vehicle(v: Mapping[str, Any], context: BuildContext) -> tuple:
    """What an allocator that observes the wrench needs of the vehicle: B, the priority weights, the thrust range,
    m, J, g and the motor lag."""
    vehicle = context.vehicle
    lags = vehicle.motor_time_constants if vehicle.motor_time_constants is not None else vehicle.motor_time_constant
    return (vehicle.allocation_matrix, _weights(v), vehicle.thrust_min, vehicle.thrust_max, vehicle.mass,
            vehicle.inertia, vehicle.gravity, lags)


def _rls(v: Mapping[str, Any], context: BuildContext) -> RlsAllocator:
    _filters_resolved(v, context, ("filter_time", "forgetting_time"))
    settings = EstimatorSettings(v["filter_time"], v["forgetting_time"], v["initial_covariance"], v["warm_up"])
    return RlsAllocator(*_observed_vehicle(v, context), settings, context.control_period)


register(Plugin(
    "allocation", "rls",
    "recursive least-squares Λ̂ from the measured wrench, then the constrained allocation for Λ̂",
    _rls,
    {
        **PRIORITY,
        "filter_time": FILTER_TIME,
        "forgetting_time": Field("number", default=0.2, low=0.0, low_open=True, unit="s",
                                 doc="old equations weigh e^(−age / this)"),
        "initial_covariance": Field("number", default=0.01, low=0.0, low_open=True, high=1e3,
                                    doc="P₀ = this · I; also caps the covariance's trace at N P₀"),
        "warm_up": WARM_UP,
    },
))


def _detector_settings(v: Mapping[str, Any], context: BuildContext) -> DetectorSettings:
    """fdi's detection keys, checked against the vehicle (OptionError naming the key)."""
    _filters_resolved(v, context, ("filter_time",))
    if v["max_failures"] > context.vehicle.rotor_count:
        raise OptionError("max_failures", f"{v['max_failures']} is more than the vehicle's "
                                          f"{context.vehicle.rotor_count} rotors")
    return DetectorSettings(v["threshold"], v["delay"], v["filter_time"], v["warm_up"], v["max_failures"])


def _fdi(v: Mapping[str, Any], context: BuildContext) -> FdiAllocator:
    return FdiAllocator(*_observed_vehicle(v, context), _detector_settings(v, context))


FDI_FIELDS = {
    **PRIORITY,
    "threshold": Field("number", default=0.7, low=0.0, low_open=True, high=1.0, high_open=True,
                       doc="loss fraction 1 − Λ above which a rotor counts as failed (a total loss is 1); smaller "
                           "losses are ignored"),
    "delay": Field("number", default=0.1, low=0.0, unit="s", doc="how long the loss must persist"),
    "filter_time": FILTER_TIME,
    "warm_up": WARM_UP,
    "max_failures": Field("integer", default=1, low=0, high=32,
                          doc="rotors that may be declared failed (at most the airframe's N)"),
}
register(Plugin(
    "allocation", "fdi",
    "a flight stack's fault detection and isolation: a residual test declares a rotor failed, the constrained "
    "allocation flies the others",
    _fdi,
    FDI_FIELDS,
))


def _fdi_relaxed_hover(v: Mapping[str, Any], context: BuildContext) -> FdiRelaxedHoverAllocator:
    settings = _detector_settings(v, context)
    vehicle = context.vehicle
    return FdiRelaxedHoverAllocator(*_observed_vehicle(v, context), settings, relaxed_hover_designs(vehicle),
                                    RELAXED_FREQUENCY ** 2 * vehicle.mass,
                                    2.0 * RELAXED_DAMPING * RELAXED_FREQUENCY * vehicle.mass)


def relaxed_hover_designs(vehicle) -> list:
    """Per rotor: the relaxed hover after its loss when that loss leaves ACAI ≤ 0 (else None, and None where none
    exists: not a flat vehicle with thrust limits, no yaw damping, or no equilibrium within the thrust range)."""
    from hexarotor.vehicle.controllability import hover_acai, rotor_loss_bounds

    if not (vehicle.flat and vehicle.thrust_limited):
        return [None] * vehicle.rotor_count
    designs = []
    for i in range(vehicle.rotor_count):
        bounds = rotor_loss_bounds(vehicle.thrust_min, vehicle.thrust_max, (i,))
        if hover_acai(vehicle.allocation_matrix, vehicle.mass * vehicle.gravity, *bounds) > 0.0:
            designs.append(None)
            continue
        designs.append(design_relaxed_hover(vehicle.allocation_matrix, (i,), vehicle.mass, vehicle.inertia,
                                            vehicle.angular_damping, vehicle.gravity, vehicle.thrust_min,
                                            vehicle.thrust_max))
    return designs


register(Plugin(
    "allocation", "fdi_relaxed_hover",
    "fdi, and where the declared rotor's loss leaves ACAI ≤ 0 (a quadrotor) Mueller & D'Andrea's relaxed hover: "
    "yaw given up, the vehicle spins and holds its position",
    _fdi_relaxed_hover,
    FDI_FIELDS,
))

# Position references (world frame) ---------------------------------------------------------------------------


def _steps(v: Mapping[str, Any], context: BuildContext) -> Steps:
    if len(v["times"]) != len(v["positions"]):
        raise OptionError("positions", f"needs one position per time ({len(v['times'])} times)")
    if any(b <= a for a, b in zip(v["times"], v["times"][1:], strict=False)):
        raise OptionError("times", "must increase strictly")
    return Steps(v["position"], v["times"], v["positions"])


register(Plugin(
    "reference", "hover", "a set point", lambda v, context: hover(v["position"]),
    {"position": Field("vector", default=(0.0, 0.0, 1.0), unit="m")},
))
register(Plugin(
    "reference", "step", "`position` until `times[0]`, then `positions[k]` from `times[k]` on", _steps,
    {
        "position": Field("vector", default=(0.0, 0.0, 1.0), unit="m"),
        "times": Field("numbers", default=(), low=0.0, unit="s", doc="increasing strictly"),
        "positions": Field("vectors", default=(), unit="m", doc="one 3-vector per time"),
    },
))


def _descent(v: Mapping[str, Any], context: BuildContext) -> Descent:
    if v["height"] is not None and not v["height"] < v["position"][2]:
        raise OptionError("height", f"{v['height']!r} m must be below the start position's z "
                                    f"({v['position'][2]!r} m): a landing descends")
    return Descent(v["position"], v["start"], v["descent_speed"], v["height"])


register(Plugin(
    "reference", "land",
    "hold `position` until `start`, then descend at `descent_speed` to `height` (default: standing on the floor)",
    _descent,
    {
        "position": Field("vector", default=(0.0, 0.0, 1.0), unit="m"),
        "start": Field("number", default=0.0, low=0.0, unit="s", doc="when the descent begins"),
        "descent_speed": Field("number", default=0.5, low=0.0, low_open=True, high=100.0, unit="m/s",
                               doc="PX4's MPC_LAND_SPEED is 0.7 m/s"),
        "height": Field("number", default=None, unit="m",
                        doc="the centre of mass's z where the descent ends; default: where the vehicle stands on "
                            "its gear on the floor (`hexarotor model` prints that height), 0 without a floor or "
                            "gear. Lower presses the gear into the floor for the rest of the flight"),
    },
))
register(Plugin(
    "reference", "circle", "counter-clockwise seen from above, starting at (cx + r, cy)",
    lambda v, context: circle(v["radius"], v["period"], v["altitude"], v["center"]),
    {
        "radius": Field("number", default=1.0, low=0.0, low_open=True, unit="m"),
        "period": Field("number", default=10.0, low=0.0, low_open=True, unit="s"),
        "altitude": Field("number", default=1.0, unit="m"),
        "center": Field("vector", default=(0.0, 0.0), length=2, unit="m"),
    },
))
register(Plugin(
    "reference", "lissajous", "per axis `offset + amplitude sin(2π frequency t + phase)`",
    lambda v, context: Sinusoid(v["amplitude"], v["frequency"], _radians(v["phase_deg"]), v["offset"]),
    {
        "amplitude": Field("vector", default=(1.0, 1.0, 0.0), unit="m"),
        "frequency": Field("vector", default=(0.1, 0.2, 0.0), low=0.0, unit="Hz"),
        "phase_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "offset": Field("vector", default=(0.0, 0.0, 1.0), unit="m"),
    },
))

# Attitude references (ZYX Euler angles or rotations; each gives both forms) ----------------------------------

register(Plugin(
    "attitude", "constant", "a fixed attitude (ZYX Euler angles)",
    lambda v, context: EulerAttitude(hover(_radians(v["value_deg"]))),
    {"value_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg")},
))
register(Plugin(
    "attitude", "lissajous", "per axis sinusoid `offset + amplitude sin(2π frequency t + phase)`",
    lambda v, context: EulerAttitude(Sinusoid(_radians(v["amplitude_deg"]), v["frequency"],
                                              _radians(v["phase_deg"]), _radians(v["offset_deg"]))),
    {
        "amplitude_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "frequency": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, unit="Hz"),
        "phase_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
        "offset_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg"),
    },
))



def _quaternion(v: Mapping[str, Any], context: BuildContext) -> AxisRotation:
    try:
        return AxisRotation(rotation_from_quaternion(v["quaternion"]))
    except ValueError as error:
        raise OptionError("quaternion", "must be finite and non-zero (it is normalised)") from error


def _rotation(v: Mapping[str, Any], context: BuildContext) -> AxisRotation:
    axis = [float(a) for a in v["axis"]]
    scale = max(abs(a) for a in axis)
    if not (math.isfinite(scale) and scale > 0.0) or math.hypot(*(a / scale for a in axis)) * scale < 1e-9:
        raise OptionError("axis", "must be a finite vector of length at least 1e-9 (it is normalised)")
    angle, rate = v["angle_deg"], v["rate_deg"]
    if angle == 0.0:
        duration = 1.0
    else:
        duration = abs(angle) / rate if rate > 0.0 else math.inf
        if not (1e-9 <= duration <= MAX_DURATION):
            raise OptionError("rate_deg", f"must turn the {abs(angle):g}° of angle_deg in 1e-9 to {MAX_DURATION:g} s "
                                          f"(a rate > 0 deg/s), got {rate!r}")
    scaled = tuple(a / scale for a in axis)
    return AxisRotation(rotation_from_euler_angles(_radians(v["initial_deg"])), scaled, math.radians(angle),
                        v["start"], duration)


register(Plugin(
    "attitude", "quaternion", "a fixed attitude given as a unit quaternion (w, x, y, z), body to world",
    _quaternion,
    {"quaternion": Field("vector", default=(1.0, 0.0, 0.0, 0.0), length=4, doc="normalised here")},
))
register(Plugin(
    "attitude", "rotation",
    "from `initial_deg`, turn by `angle_deg` about the body axis `axis` at the mean rate `rate_deg` from `start` "
    "(rate 1 − cos shaped: zero at both ends), then hold; 360 about (0, 1, 0) is a pitch flip",
    _rotation,
    {
        "initial_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg", doc="ZYX Euler angles of the start"),
        "axis": Field("vector", default=(0.0, 1.0, 0.0), doc="body axis of the turn (normalised here)"),
        "angle_deg": Field("number", default=360.0, unit="deg", doc="signed: right-handed about `axis`"),
        "rate_deg": Field("number", default=360.0, low=0.0, unit="deg/s", doc="mean rate (the peak is twice it)"),
        "start": Field("number", default=0.0, low=0.0, unit="s"),
    },
))

# Disturbances (an external wrench on the body) ---------------------------------------------------------------

register(Plugin("disturbance", "none", "no external wrench", lambda v, context: NoDisturbance()))
register(Plugin(
    "disturbance", "constant", "a constant force and torque on the vehicle, world frame, at its centre of mass",
    lambda v, context: ConstantWrench(v["force"], v["torque"]),
    {
        "force": Field("vector", default=(0.0, 0.0, 0.0), unit="N", doc="world frame"),
        "torque": Field("vector", default=(0.0, 0.0, 0.0), unit="N·m", doc="world frame, about the centre of mass"),
    },
))

register(Plugin(
    "disturbance", "wind",
    "a mean wind plus Dryden turbulence (seeded) plus a 1 − cos gust, acting through the body drag (the airframe's, "
    "or the wind's own quadratic drag for an airframe without one)",
    lambda v, context: Wind(v["velocity"], v["turbulence_std"], v["turbulence_length"], v["drag"],
                            v["gust_velocity"], v["gust_start"], v["gust_duration"]),
    {
        "velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="m/s", doc="mean wind, world frame"),
        "turbulence_std": Field("vector", default=(0.0, 0.0, 0.0), low=0.0, unit="m/s",
                                doc="σ of the Dryden turbulence along world x, y, z (MIL-HDBK-1797 light "
                                    "turbulence at 3 m: 1.5, 1.5, 0.77)"),
        "turbulence_length": Field("vector", default=(23.0, 23.0, 3.05), low=0.0, low_open=True, unit="m",
                                   doc="Dryden scale lengths (MIL-HDBK-1797 at 3 m altitude)"),
        "drag": Field("vector", default=None, low=0.0, unit="N·s²/m²",
                      doc="k of the body drag −kᵢ |vᵢ| vᵢ on each body axis i of the air-relative velocity; default "
                          "[0.06, 0.06, 0.1] (½ρC_dA, estimated for a 0.1 m² frame) for an airframe without a body "
                          "drag of its own, none for one with it (the wind then acts through the airframe's)"),
        "gust_velocity": Field("vector", default=(0.0, 0.0, 0.0), unit="m/s", doc="peak of the 1 − cos gust"),
        "gust_start": Field("number", default=math.inf, low=0.0, allow_inf=True, unit="s",
                            doc="inf = no gust"),
        "gust_duration": Field("number", default=1.0, low=0.0, low_open=True, unit="s"),
    },
))

# Sensors (what the controller measures) ----------------------------------------------------------------------

SENSOR_NOISE = {
    "position_noise_std": Field("number", default=0.0, low=0.0, unit="m", doc="σ of each world coordinate"),
    "velocity_noise_std": Field("number", default=0.0, low=0.0, unit="m/s", doc="σ of each world component"),
    "attitude_noise_std_deg": Field("number", default=0.0, low=0.0, unit="deg", doc="σ of each Euler angle"),
    "angular_velocity_noise_std": Field("number", default=0.0, low=0.0, unit="rad/s", doc="σ of each body rate"),
}


def _noise(v: Mapping[str, Any]) -> tuple[float, ...]:
    return ((v["position_noise_std"],) * 3 + (v["velocity_noise_std"],) * 3
            + (math.radians(v["attitude_noise_std_deg"]),) * 3 + (v["angular_velocity_noise_std"],) * 3)


register(Plugin(
    "sensors", "gaussian", "the true state plus white Gaussian noise (all σ zero: exact), drawn from `seed`",
    lambda v, context: GaussianSensors(_noise(v)), SENSOR_NOISE,
))

register(Plugin(
    "sensors", "realistic",
    "Gaussian noise plus a constant bias, a delay and a slower update rate (sample and hold)",
    lambda v, context: RealisticSensors(
        _noise(v), (*v["position_bias"], *v["velocity_bias"], *_radians(v["attitude_bias_deg"]),
                    *v["angular_velocity_bias"]), v["delay_steps"], v["hold_steps"]),
    {
        **SENSOR_NOISE,
        "position_bias": Field("vector", default=(0.0, 0.0, 0.0), unit="m", doc="added to the position"),
        "velocity_bias": Field("vector", default=(0.0, 0.0, 0.0), unit="m/s", doc="added to the velocity"),
        "attitude_bias_deg": Field("vector", default=(0.0, 0.0, 0.0), unit="deg", doc="added to the Euler angles"),
        "angular_velocity_bias": Field("vector", default=(0.0, 0.0, 0.0), unit="rad/s",
                                       doc="added to the body rates (a gyro bias)"),
        "delay_steps": Field("integer", default=0, low=0, high=200,
                             doc="the measurement is this many control steps old (1 ms each at 1 kHz)"),
        "hold_steps": Field("integer", default=1, low=1, high=100_000,
                            doc="a new measurement every this many control steps, held in between"),
    },
))

# Fault models (one per [[faults]] entry) ---------------------------------------------------------------------


ROTORS = Field("rotors", doc="numbering: `models/README.md`")
START = Field("number", low=0.0, high=MAX_DURATION, unit="s",
              doc="when the fault begins; before the flight ends (unless --duration shortens it)")
EFFECTIVENESS = Field("number_or_numbers", low=0.0, high=1.0, doc="Λ: one value, or one per rotor")
END = Field("number", default=math.inf, low=0.0, unit="s", allow_inf=True,
            doc="when the rotor recovers at once (after start + ramp); inf = never; several entries make "
                "intermittent faults")


def _after_start(v: Mapping[str, Any], ramp: float = 0.0) -> None:
    if not v["end"] > v["start"] + ramp:
        raise OptionError("end", f"must be after start{' + ramp' if ramp else ''} ({v['start'] + ramp:g} s)")


def _per_rotor(v: Mapping[str, Any]) -> tuple[float, ...]:
    """`effectiveness`: one value per listed rotor, or one for all."""
    rotors, effectiveness = v["rotors"], v["effectiveness"]
    if not isinstance(effectiveness, tuple):
        return (effectiveness,) * len(rotors)
    if len(effectiveness) != len(rotors):
        raise OptionError("effectiveness", f"needs one value per rotor ({len(rotors)}) or a single value")
    return effectiveness


DETECTED = Field("bool", default=False,
                 doc="the flight controller is told the rotors' effectiveness from `start` (PX4's failure "
                     "injection) instead of finding it: fdi and fdi_relaxed_hover take it without their residual "
                     "test; an allocation without a detector refuses it")


def _loss_of_effectiveness(v: Mapping[str, Any], context: BuildContext) -> Fault:
    effectiveness = _per_rotor(v)
    _after_start(v, v["ramp"])
    return Fault(v["rotors"], effectiveness, v["start"], v["ramp"], v["end"], detected=v["detected"])


register(Plugin(
    "fault", "loss_of_effectiveness",
    "rotors deliver Λ · commanded thrust from `start`, abruptly or ramped, until `end`; overlapping faults multiply",
    _loss_of_effectiveness,
    {
        "rotors": ROTORS,
        "effectiveness": EFFECTIVENESS,
        "start": START,
        "ramp": Field("number", default=0.0, low=0.0, high=MAX_DURATION, unit="s",
                      doc="0 = abrupt; else Λ falls linearly from 1 over this long"),
        "end": END,
        "detected": DETECTED,
    },
))


def _stuck(v: Mapping[str, Any], context: BuildContext) -> Fault:
    _after_start(v)
    if v["thrust"] is not None and v["speed"] is not None:
        raise OptionError("speed", "give thrust (N) or speed (rad/s), not both")
    if v["thrust"] is not None:  # (on rotor-speed motors the flight holds the speed √(thrust/k_T): for_rotors)
        return Fault(v["rotors"], (0.0,) * len(v["rotors"]), v["start"], 0.0, v["end"], "stuck", v["thrust"])
    value = math.nan if v["speed"] is None else v["speed"]
    return Fault(v["rotors"], (1.0,) * len(v["rotors"]), v["start"], 0.0, v["end"], "hold", value)


register(Plugin(
    "fault", "stuck",
    "from `start` until `end`, whatever the command: the thrust frozen at `thrust` (a rotor-speed motor: its speed "
    "held at √(thrust/k_T)), or the motor's speed held at `speed` (at once: a seized or runaway motor), or (neither "
    "given) the motor frozen where it is; at `end` the motor restarts from there",
    _stuck,
    {"rotors": ROTORS,
     "thrust": Field("number", default=None, low=0.0, unit="N", doc="the frozen thrust, within the rotor's range"),
     "speed": Field("number", default=None, low=0.0, unit="rad/s",
                    doc='motor = "speed" rotors: the held rotor speed, within speed_min and speed_max'),
     "start": START, "end": END},
))


def _timed(mode: str, value_key: str | None = None) -> Callable[[Mapping[str, Any], BuildContext], Fault]:
    """A fault of `mode` on the listed rotors from `start` until `end`, its value from `value_key`."""

    def build(v: Mapping[str, Any], context: BuildContext) -> Fault:
        _after_start(v)
        value = float(v[value_key]) if value_key else 0.0
        return Fault(v["rotors"], (1.0,) * len(v["rotors"]), v["start"], 0.0, v["end"], mode, value,
                     detected=v.get("detected", False))

    return build


register(Plugin(
    "fault", "motor_off",
    "the motors switched off at `start`: their target speed (or thrust) is 0, so they coast down on τ_down; "
    "on until `end`",
    _timed("off"), {"rotors": ROTORS, "start": START, "end": END, "detected": DETECTED},
))


def _propeller_lost(v: Mapping[str, Any], context: BuildContext) -> Fault:
    _after_start(v)
    return Fault(v["rotors"], (0.0,) * len(v["rotors"]), v["start"], 0.0, v["end"], detected=v["detected"])


register(Plugin(
    "fault", "propeller_lost",
    "the propellers fly off at `start`: thrust and drag torque 0 at once (the motor spins on); until `end`",
    _propeller_lost, {"rotors": ROTORS, "start": START, "end": END, "detected": DETECTED},
))

register(Plugin(
    "fault", "sluggish", "the motors' time constants multiplied by `factor` from `start` until `end`",
    _timed("sluggish", "factor"),
    {"rotors": ROTORS, "factor": Field("number", low=0.0, low_open=True, high=1e3, doc="τ → factor · τ"),
     "start": START, "end": END},
))

register(Plugin(
    "fault", "delayed", "the motors receive their commands `steps` control steps late, from `start` until `end`",
    _timed("delay", "steps"),
    {"rotors": ROTORS, "steps": Field("integer", low=1, high=1000, doc="the pure delay, in control steps"),
     "start": START, "end": END},
))


def _propeller_damage(v: Mapping[str, Any], context: BuildContext) -> Fault:
    _after_start(v)
    return Fault(v["rotors"], (v["thrust_factor"],) * len(v["rotors"]), v["start"], 0.0, v["end"], "damage",
                 v["torque_factor"], v["imbalance"], detected=v["detected"])


register(Plugin(
    "fault", "propeller_damage",
    "a damaged propeller from `start` until `end`: its thrust × thrust_factor (k_T) and its drag torque × "
    "torque_factor (k_Q), apart",
    _propeller_damage,
    {"rotors": ROTORS,
     "thrust_factor": Field("number", low=0.0, low_open=True, high=1.0, doc="k_T → factor · k_T"),
     "torque_factor": Field("number", low=0.0, high=2.0, doc="k_Q → factor · k_Q"),
     "imbalance": Field("number", default=0.0, low=0.0, high=1e-2, unit="kg·m",
                        doc="the mass imbalance the damage adds (mass × eccentricity): a force imbalance × ω² "
                            "rotating with the rotor, which the onboard accelerometer sees"),
     "start": START, "end": END, "detected": DETECTED},
))


def _bias(v: Mapping[str, Any], context: BuildContext) -> Fault:
    _after_start(v)
    return Fault(v["rotors"], (1.0,) * len(v["rotors"]), v["start"], 0.0, v["end"], "bias", v["offset"])


register(Plugin(
    "fault", "bias", "an additive thrust error `offset` on the rotors from `start` until `end`",
    _bias,
    {"rotors": ROTORS,
     "offset": Field("number", low=-1e4, high=1e4, unit="N",
                     doc="added to the delivered thrust (may be negative); the sum stays within the rotor's range"),
     "start": START, "end": END},
))


def _oscillating(v: Mapping[str, Any], context: BuildContext) -> Fault:
    mean = _per_rotor(v)
    _after_start(v)
    return Fault(v["rotors"], mean, v["start"], 0.0, v["end"], "oscillate", 0.0, v["amplitude"], v["frequency"])


register(Plugin(
    "fault", "oscillating",
    "Λ(t) = clip(effectiveness + amplitude sin(2π frequency (t − start)), 0, 1) from `start` until `end`",
    _oscillating,
    {
        "rotors": ROTORS,
        "effectiveness": EFFECTIVENESS,
        "amplitude": Field("number", low=0.0, high=1.0, doc="of Λ"),
        "frequency": Field("number", low=0.0, low_open=True, unit="Hz", doc="below half the control rate"),
        "start": START,
        "end": END,
    },
))
from hexarotor.plugins import onboard as _onboard  # noqa: E402, F401  (the onboard sensor suite)
from hexarotor.plugins import px4 as _px4  # noqa: E402, F401  (PX4's stack)
