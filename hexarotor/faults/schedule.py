"""Rotor faults. Each fault acts on some rotors from `start` (s) until `end` (s; the rotor then recovers at once) or
forever, in one of these modes:

- `scale` (loss of effectiveness): the rotor delivers Λᵢ · its thrust, abruptly (ramp = 0) or ramped linearly over
  `ramp` seconds to its effectiveness;
- `oscillate`: Λᵢ(t) = clip(effectiveness + amplitude · sin(2π frequency (t − start)), 0, 1);
- `stuck`: the thrust is frozen at `value` (N) whatever the command (Λᵢ = 0 and an offset of `value`);
- `bias`: an additive thrust error of `value` (N) on top of the scaled thrust;

and, on the motor model (hexarotor.physics.rotors), through the rotor stage's motor-fault section:

- `hold`: the motor's state (ω for a rotor-speed motor, the thrust for a thrust lag) frozen where it is (`value`
  NaN) or held at `value`, whatever the command; at `end` the motor restarts from there;
- `off`: the motor switched off: its target is 0 (below speed_min), so it coasts down on τ_down;
- `sluggish`: its time constants multiplied by `value`;
- `delay`: its command held back by `value` whole control steps (a pure delay);
- `damage`: a damaged propeller: thrust × `effectiveness` (k_T) and drag torque × `value` (k_Q), apart.

MuJoCo's actuator `forcerange` keeps the delivered thrust, offsets included, within the rotor's range; a stuck
value outside it is refused when the flight is built (`hexarotor.scenario.build`).

Overlapping faults multiply their Λ and add their offsets. Delivered thrust = Λᵢ · (the motor's thrust) + offsetᵢ,
applied by the rotor stage (hexarotor.physics.rotors), which writes it to MuJoCo's `ctrl` (the actuators have unit
gain, and their gear scales the thrust and drag torque together); the engine's kernel evaluates the table
(`fault_kernel`) at every control step, per vehicle of a batch.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from hexarotor.controllers.kernel import KernelSpec
from hexarotor.physics.rotors import MOTOR_FAULTS

MODES = ("scale", "oscillate", "stuck", "bias", "hold", "off", "sluggish", "delay", "damage")
SCALE, OSCILLATE, STUCK, BIAS, HOLD, OFF, SLUGGISH, DELAY, DAMAGE = range(9)


@dataclass(frozen=True)
class Fault:
    """A fault on `rotors` (1-based) in `mode` (see the module). `effectiveness` holds one value per listed rotor
    (Λ for `scale`, the mean for `oscillate`; unused by `stuck` and `bias`); `value` is the stuck thrust or the
    bias (N); `amplitude` (of Λ) and `frequency` (Hz) shape `oscillate`; `amplitude` is a `damage`'s added imbalance
    (kg·m)."""

    rotors: tuple[int, ...]
    effectiveness: tuple[float, ...]
    start: float
    ramp: float = 0.0
    end: float = math.inf
    mode: str = "scale"
    value: float = 0.0
    amplitude: float = 0.0
    frequency: float = 0.0
    #: PX4's detected failure (`detected = true`): the flight controller is told the rotors' effectiveness from
    #: `start` (see `told`) instead of leaving it to its detector.
    detected: bool = False

    def __post_init__(self) -> None:
        if not self.rotors or any(r < 1 for r in self.rotors):
            raise ValueError(f"rotors must be rotor numbers from 1, got {self.rotors}")
        if len(self.effectiveness) != len(self.rotors):
            raise ValueError("effectiveness needs one value per rotor")
        if any(not 0.0 <= e <= 1.0 for e in self.effectiveness):
            raise ValueError(f"effectiveness must be in [0, 1], got {self.effectiveness}")
        if self.start < 0.0 or self.ramp < 0.0 or not self.end > self.start + self.ramp:
            raise ValueError("need start ≥ 0, ramp ≥ 0 and end > start + ramp")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not all(math.isfinite(x) for x in (self.amplitude, self.frequency)):
            raise ValueError("amplitude and frequency must be finite")
        if not (math.isfinite(self.value) or (self.mode == "hold" and math.isnan(self.value))):
            raise ValueError("value must be finite (NaN only for hold: frozen where it is)")
        if self.mode == "sluggish" and not self.value > 0.0:
            raise ValueError(f"a sluggish rotor's time-constant factor must be > 0, got {self.value!r}")
        if self.mode == "delay" and not (self.value >= 1 and self.value == int(self.value)):
            raise ValueError(f"a delay must be a whole number ≥ 1 of control steps, got {self.value!r}")
        if self.mode == "damage" and (not self.value >= 0.0 or any(e == 0.0 for e in self.effectiveness)):
            raise ValueError("a damaged propeller needs a thrust factor > 0 and a torque factor ≥ 0")

    def describe(self) -> str:
        """One line for the fault_start event."""
        rotors = ", ".join(str(r) for r in self.rotors)
        values = ", ".join(f"{e:g}" for e in self.effectiveness)
        if self.mode == "stuck":
            return f"rotors {rotors}: thrust stuck at {self.value:g} N"
        if self.mode == "bias":
            return f"rotors {rotors}: thrust error of {self.value:+g} N"
        if self.mode == "hold":
            where = "where it is" if math.isnan(self.value) else f"at {self.value:g}"
            return f"rotors {rotors}: motor stuck {where}"
        if self.mode == "off":
            return f"rotors {rotors}: motor off (coasting down)"
        if self.mode == "sluggish":
            return f"rotors {rotors}: motor time constants × {self.value:g}"
        if self.mode == "delay":
            return f"rotors {rotors}: commands delayed by {int(self.value)} control step(s)"
        if self.mode == "damage":
            shaken = f", imbalance {self.amplitude:g} kg·m" if self.amplitude else ""
            return f"rotors {rotors}: propeller damaged: thrust × {values}, drag torque × {self.value:g}{shaken}"
        if self.mode == "oscillate":
            return (f"rotors {rotors}: effectiveness oscillates around {values} by ±{self.amplitude:g} at "
                    f"{self.frequency:g} Hz")
        verb = "ramps to" if self.ramp > 0 else "drops to"
        return f"rotors {rotors}: effectiveness {verb} {values}"

    def told(self) -> list[tuple[int, float, float, float]]:
        """What a detected fault tells the flight controller: (rotor index 0…N−1, start s, end s, effectiveness:
        the fault's final Λ, 0 for a motor off) per rotor; nothing for an undetected one."""
        if not self.detected:
            return []
        values = (0.0,) * len(self.rotors) if self.mode == "off" else self.effectiveness
        return [(r - 1, self.start, self.end, float(e)) for r, e in zip(self.rotors, values, strict=True)]

    def lost_rotors(self) -> tuple[int, ...]:
        """Rotors this fault leaves without any thrust of their own (Λ = 0 or stuck at zero)."""
        if self.mode == "scale":
            return tuple(r for r, e in zip(self.rotors, self.effectiveness, strict=True) if e == 0.0)
        if self.mode == "stuck" and self.value == 0.0:
            return self.rotors
        if self.mode == "off":
            return self.rotors
        return ()


@njit(cache=True)
def effectiveness_at(t: float, kinds: np.ndarray, masks: np.ndarray, targets: np.ndarray, times: np.ndarray,
                     shapes: np.ndarray, out: np.ndarray, offset: np.ndarray, motor: np.ndarray) -> None:
    """Λ(t), the thrust offsets (N, newtons) and the motor faults (7 per rotor: hexarotor.physics.rotors) of the R
    rotors (R = len(out)) from the fault table: kinds (n), masks and targets (n×R), times (n×3: start, ramp, end)
    and shapes (n×3: value, amplitude, frequency). A stuck rotor holds the value of the last active `stuck` entry
    (stuck faults do not add up); biases add on top; time-constant and torque factors multiply; the longest delay
    and the last hold act."""
    if motor.shape[0] < MOTOR_FAULTS * out.shape[0]:  # (numba checks no bounds: a short row would be overrun)
        raise ValueError("the motor-fault rows hold fewer than MOTOR_FAULTS values per rotor")
    for i in range(out.shape[0]):
        effectiveness, bias, held, stuck = 1.0, 0.0, 0.0, False
        hold, hold_value, tau_factor, delay, torque, off, imbalance = 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0
        for k in range(kinds.shape[0]):
            start, ramp, end = times[k, 0], times[k, 1], times[k, 2]
            if masks[k, i] == 0.0 or t < start or t >= end:
                continue
            kind = kinds[k]
            if kind == 0:  # scale
                progress = 1.0 if ramp <= 0.0 else min((t - start) / ramp, 1.0)
                effectiveness *= 1.0 - (1.0 - targets[k, i]) * progress
            elif kind == 1:  # oscillate
                level = targets[k, i] + shapes[k, 1] * math.sin(2.0 * math.pi * shapes[k, 2] * (t - start))
                effectiveness *= min(max(level, 0.0), 1.0)
            elif kind == 2:  # stuck
                stuck, held = True, shapes[k, 0]
            elif kind == 3:  # bias
                bias += shapes[k, 0]
            elif kind == 4:  # hold the motor state
                value = shapes[k, 0]
                hold, hold_value = (1.0, 0.0) if math.isnan(value) else (2.0, value)
            elif kind == 5:  # motor off
                off = 1.0
            elif kind == 6:  # sluggish
                tau_factor *= shapes[k, 0]
            elif kind == 7:  # delay
                delay = max(delay, shapes[k, 0])
            else:  # damaged propeller: thrust × target (Λ), torque × value: the torque's own factor is value / target
                effectiveness *= targets[k, i]
                torque *= shapes[k, 0] / targets[k, i]
                imbalance += shapes[k, 1]  # (the damage's imbalance, kg·m, in the amplitude's place)
        out[i] = 0.0 if stuck else effectiveness
        offset[i] = bias + held
        m = motor[MOTOR_FAULTS * i:MOTOR_FAULTS * i + MOTOR_FAULTS]
        m[0], m[1], m[2], m[3], m[4], m[5], m[6] = hold, hold_value, tau_factor, delay, torque, off, imbalance


@njit(cache=True, _nrt=False)
def fault_kernel(t: float, p: np.ndarray, out: np.ndarray, offset: np.ndarray, motor: np.ndarray) -> None:
    """Λ(t), offsets (R = len(out) each) and motor faults (7R) from a flat fault table p = [n, kinds (n), masks
    (R n), targets (R n), times (3n), shapes (3n)], all row-major."""
    n = int(p[0])
    rotors = out.shape[0]
    if n == 0:  # no fault: what effectiveness_at gives, without its tables' views (≈80 ns a call, measured)
        for i in range(rotors):
            out[i] = 1.0
            offset[i] = 0.0
            m = motor[MOTOR_FAULTS * i:MOTOR_FAULTS * i + MOTOR_FAULTS]
            m[0], m[1], m[2], m[3], m[4], m[5], m[6] = 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0
        return
    at = 1 + n
    width = rotors * n
    effectiveness_at(t, p[1:at], p[at:at + width].reshape((n, rotors)),
                     p[at + width:at + 2 * width].reshape((n, rotors)),
                     p[at + 2 * width:at + 2 * width + 3 * n].reshape((n, 3)),
                     p[at + 2 * width + 3 * n:at + 2 * width + 6 * n].reshape((n, 3)), out, offset, motor)


@dataclass(frozen=True)
class FaultSchedule:
    """An ordered list of faults of a vehicle with `rotor_count` rotors, compiled to flat arrays for the per-step
    kernel."""

    faults: tuple[Fault, ...] = ()
    rotor_count: int = 6
    _table: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.faults)
        for fault in self.faults:
            if max(fault.rotors) > self.rotor_count:
                raise ValueError(f"rotor {max(fault.rotors)} does not exist: the vehicle has {self.rotor_count} "
                                 "rotors")
        kinds = np.array([MODES.index(f.mode) for f in self.faults], dtype=np.float64)
        masks, targets = np.zeros((n, self.rotor_count)), np.ones((n, self.rotor_count))
        for k, fault in enumerate(self.faults):
            for rotor, value in zip(fault.rotors, fault.effectiveness, strict=True):
                masks[k, rotor - 1] = 1.0
                targets[k, rotor - 1] = value
        times = np.array([(f.start, f.ramp, f.end) for f in self.faults], dtype=np.float64).reshape(n, 3)
        shapes = np.array([(f.value, f.amplitude, f.frequency) for f in self.faults], dtype=np.float64).reshape(n, 3)
        object.__setattr__(self, "_table", (kinds, masks, targets, times, shapes))

    def told(self) -> list[tuple[int, float, float, float]]:
        """Every detected fault's (rotor index, start, end, effectiveness) (Fault.told)."""
        return [entry for fault in self.faults for entry in fault.told()]

    @property
    def has_offsets(self) -> bool:
        """True when a fault adds thrust of its own (stuck, bias): the engine then writes the actuator biases."""
        return any(f.mode in ("stuck", "bias") for f in self.faults)

    @property
    def delay_capacity(self) -> int:
        """Control steps of commands the rotor stage keeps for the longest delay (0: no delay fault)."""
        delays = [int(f.value) for f in self.faults if f.mode == "delay"]
        return max(delays) + 1 if delays else 0

    @property
    def needs_aerodynamic_stage(self) -> bool:
        """True when a fault adds a wrench of its own through xfrc (a damaged propeller's torque)."""
        return any(f.mode == "damage" for f in self.faults)

    def for_rotors(self, speed_rotors: np.ndarray, thrust_coefficients: np.ndarray) -> "FaultSchedule":
        """The schedule as the rotor stage flies it: a `stuck` thrust f on a rotor-speed motor becomes its speed held
        at √(f/k_T) (so that its speed and thrust stay one state), one fault per rotor; the rest as they are."""
        faults = []
        for fault in self.faults:
            if fault.mode != "stuck" or not any(speed_rotors[r - 1] for r in fault.rotors):
                faults.append(fault)
                continue
            for rotor in fault.rotors:
                if speed_rotors[rotor - 1]:
                    held = math.sqrt(max(fault.value, 0.0) / float(thrust_coefficients[rotor - 1]))
                    faults.append(replace(fault, rotors=(rotor,), effectiveness=(1.0,), mode="hold", value=held))
                else:
                    faults.append(replace(fault, rotors=(rotor,), effectiveness=(0.0,)))
        return self if len(faults) == len(self.faults) and all(
            a is b for a, b in zip(faults, self.faults, strict=True)) else FaultSchedule(tuple(faults),
                                                                                         self.rotor_count)

    @classmethod
    def of(cls, faults: Sequence[Fault], rotor_count: int = 6) -> "FaultSchedule":
        """Schedule from a sequence of faults of a vehicle with `rotor_count` rotors."""
        return cls(tuple(faults), rotor_count)

    @property
    def first_start(self) -> float | None:
        """Start time (s) of the earliest fault, None without faults."""
        return min((f.start for f in self.faults), default=None)

    def kernel_parameters(self) -> np.ndarray:
        """The flat table `fault_kernel` reads."""
        return np.concatenate([[len(self.faults)], *(a.ravel() for a in self._table)])

    def kernel(self) -> KernelSpec:
        """The engine's fault-stage kernel, f(t, p, effectiveness_out[N], offset_out[N], motor_out[6N]), and its
        table."""
        return KernelSpec(fault_kernel, self.kernel_parameters())

    def effectiveness(self, t: float) -> np.ndarray:
        """Λ(t), N values."""
        return self.effectiveness_and_offset(t)[0]

    def effectiveness_and_offset(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Λ(t) and the thrust offsets (newtons), N values each."""
        out, offset = np.empty(self.rotor_count), np.empty(self.rotor_count)
        effectiveness_at(t, *self._table, out, offset, np.empty(MOTOR_FAULTS * self.rotor_count))
        return out, offset

    def motor_faults(self, t: float) -> np.ndarray:
        """The motor-fault section at t (N × MOTOR_FAULTS: hold mode, held value, τ factor, delay, torque factor,
        off, imbalance)."""
        out, offset = np.empty(self.rotor_count), np.empty(self.rotor_count)
        motor = np.empty(MOTOR_FAULTS * self.rotor_count)
        effectiveness_at(t, *self._table, out, offset, motor)
        return motor.reshape(self.rotor_count, MOTOR_FAULTS)

    def events(self) -> list[tuple[float, str, str]]:
        """(time_s, kind, message) for every fault start, ramp end and recovery, in time order."""
        events = []
        for fault in self.faults:
            rotors = ", ".join(str(r) for r in fault.rotors)
            events.append((fault.start, "fault_start", fault.describe()))
            for rotor in fault.lost_rotors():
                events.append((fault.start + fault.ramp, "rotor_lost",
                               f"rotor {rotor}: total loss: it delivers no thrust of its own "
                               "(`hexarotor model` shows whether the others keep hover)"))
            if fault.ramp > 0:
                events.append((fault.start + fault.ramp, "fault_ramp_end", f"rotors {rotors}: ramp complete"))
            if math.isfinite(fault.end):
                events.append((fault.end, "fault_recovery", f"rotors {rotors}: effectiveness back to 1"))
        return sorted(events, key=lambda e: e[0])
