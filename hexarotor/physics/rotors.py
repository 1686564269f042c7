"""Rotor physics between the thrust commands and MuJoCo: the motor model, integrated exactly over each physics step,
and the optional aerodynamic terms of the rotors and the body.

MuJoCo's rotor actuators are plain force actuators (no dynamics of their own): before every physics step of length
h this stage sets each actuator's `ctrl` to the exact mean over the step of the thrust its motor delivers, so that
RK4, which holds `ctrl` over the step, applies exactly that impulse. Per rotor i, with command c (N):

- `thrust_lag`: x = thrust (N), ẋ = (c − x)/τ (τ = 0: x = c, an ideal actuator);
- `speed`: x = ω (rad/s), ω_c = √(c / k_T) clipped to [speed_min, speed_max], ω̇ = (ω_c − ω)/τ with τ = τ_up
  when ω_c > ω else τ_down; thrust k_T ω², drag torque k_Q ω² (the actuator's gear holds k_Q/k_T).

Over a step x(t) = x_c + e·a(t), e = x − x_c, a(t) = exp(−t/τ), so exactly
  x(h) = x_c + e·a,   mean x = x_c + e·m₁,   mean x² = x_c² + 2 x_c e m₁ + e² m₂,
  a = exp(−h/τ), m₁ = (τ/h)(1 − a), m₂ = (τ/2h)(1 − a²).
The direction of a step (up or down) cannot change within it, so the choice of τ is exact too.

The delivered thrust clip(Λ · mean + offset) (to the force range) is what the stage writes to `ctrl` (the actuators
have unit gain and no bias) and what it logs: the impulse of the step divided by h. Faults on the physics
(hexarotor.faults.schedule) reach this stage through the motor-fault section of the row: a held motor state
(stuck), a motor switched off (coasting down on τ_down), a scaled time constant (sluggish), a pure delay of whole
control steps, and a torque factor apart from the thrust's (a damaged propeller).

Aerodynamic terms (all optional, off unless the airframe gives them; a wrench at the centre of mass through the free
joint's `qfrc_applied`, with the scenario's disturbance, which then goes there too instead of `xfrc_applied`):
- rotor drag (H-force) −k_D ω P v_air at each hub, P = I − a aᵀ, v_air = Rᵀ(v − v_wind) + Ω × r (PX4's
  rotorDragCoefficient), and the rolling moment −k_roll ω P v_air (PX4's rollingMomentCoefficient);
- body drag F_b = −D_lin ⊙ v_b − D_quad ⊙ |v_b| ⊙ v_b on the body-frame air velocity v_b = Rᵀ(v − v_wind);
- ground effect (Cheeseman & Bennett 1955): thrust × 1/(1 − (R/4z)²) at hub height z above the floor (z = 0),
  z held ≥ R/2 (a ratio of at most 4/3), as an extra force along the axis at the hub;
- rotor inertia J_r: the reaction torque −s Λ J_r ω̇ a of the spin's acceleration and the gyroscopic torque
  −Ω × (s Λ J_r ω a) (s = +1 ccw, −1 cw), both as step means; Λ scales the spinning inertia with the propeller it
  stands for (the propeller dominates a small motor's J_r, as in PX4's gz x500, whose rotor link carries both: a
  lost propeller, Λ = 0, leaves none — the motor bell's own share is not modelled apart);
- a battery: the shaft power Σ Λᵢ cᵢ k_Q ω³ (the step's exact mean; cᵢ a damaged propeller's torque factor: the
  aerodynamic drag torque, Λᵢ cᵢ k_Q ω², times ω), of the motors that are on, over the efficiency drains its energy
  E; the voltage falls linearly from full to empty with the energy drawn, and every speed rotor's speed_max with
  the voltage (speed_max · V/V_full). Once all of E is drawn the battery is empty: the ESCs cut every speed motor
  (they coast down; `B_EMPTY` set), as a LiPo's protection does at its cut-off voltage.
Speed-dependent terms need the `speed` motor; the H-force and rolling moment scale with Λ (a lost propeller has
none).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

MOTORS = ("thrust_lag", "speed")
THRUST_LAG, SPEED = 0, 1

#: The rotor-speed feedback a controller or allocator may ask for (hexarotor.controllers.kernel): N speeds (rad/s),
#: then where they come from (FEEDBACK_NONE; FEEDBACK_ESC: the onboard suite's ESC telemetry, the last reading
#: held; FEEDBACK_TRUE: the rotors' own speeds, for the sensor models that hand over the true state), then their
#: age (s: how long ago the held reading was sampled; 0 for the true speeds).
FEEDBACK_EXTRAS = 2
FEEDBACK_NONE, FEEDBACK_ESC, FEEDBACK_TRUE = 0.0, 1.0, 2.0

# Per-rotor parameters, each N wide, from the start of the row (offset = field · N).
(P_KIND, P_TAU_UP, P_TAU_DOWN, P_KT, P_SPEED_MIN, P_SPEED_MAX, P_INERTIA, P_DRAG, P_ROLL, P_RADIUS, P_TORQUE,
 P_CTRL_MIN, P_CTRL_MAX, P_FORCE_MIN, P_FORCE_MAX, P_A_UP, P_M1_UP, P_M2_UP, P_A_DOWN, P_M1_DOWN, P_M2_DOWN,
 P_SPIN) = range(22)
PER_ROTOR = 22
# Then 3N hub positions and 3N axes (body frame), then the body's terms.
(B_DRAG_LINEAR, B_DRAG_QUADRATIC, B_GROUND, B_EXTRAS, B_STEP, B_CAPACITY) = (0, 3, 6, 7, 8, 9)
# The battery (all 0: none): its energy (J), full and empty voltages (V), the motors' efficiency, the energy drawn
# so far (J) and whether it is empty (1 once the ESCs cut the motors; the row's state: reset with it at every run).
(B_BATTERY_ENERGY, B_VOLTAGE_FULL, B_VOLTAGE_EMPTY, B_EFFICIENCY, B_DRAWN, B_EMPTY) = (10, 11, 12, 13, 14, 15)
BODY_SIZE = 16
# Motor faults (7 per rotor, written by the fault stage at every control step): hold mode (0 none, 1 frozen where
# it is, 2 held at the value), held value, time-constant factor, delay (control steps), torque factor, off (1), the
# imbalance a damaged propeller adds (kg·m: only the onboard accelerometer sees it, hexarotor.sensing.onboard).
(F_HOLD, F_HOLD_VALUE, F_TAU_FACTOR, F_DELAY, F_TORQUE, F_OFF, F_IMBALANCE) = range(7)
MOTOR_FAULTS = 7
#: Most control steps a delayed-rotor fault may hold a command back.
MAX_DELAY_STEPS = 1000
#: Ground effect: the hub height is held at least this many propeller radii above the floor.
GROUND_MIN_HEIGHT = 0.5


@njit(cache=True)
def geometry_at(rotors: int) -> int:
    """Offset of the hub positions (3N), then the axes (3N)."""
    return PER_ROTOR * rotors


@njit(cache=True)
def body_at(rotors: int) -> int:
    return (PER_ROTOR + 6) * rotors


@njit(cache=True)
def faults_at(rotors: int) -> int:
    """Offset of the motor-fault section (6N, rotor-major: rotor i's six at faults_at + 6 i)."""
    return body_at(rotors) + BODY_SIZE


@njit(cache=True)
def state_at(rotors: int) -> int:
    """Offset of the state: motor states x (N), delivered-thrust sums (N), substeps summed (1), ring index (1),
    then the delay ring (capacity × N)."""
    return faults_at(rotors) + MOTOR_FAULTS * rotors


@njit(cache=True)
def row_size(rotors: int, capacity: int) -> int:
    return state_at(rotors) + 2 * rotors + 2 + capacity * rotors


@njit(cache=True)
def step_factors(tau: float, h: float) -> tuple[float, float, float]:
    """(a, m₁, m₂) of the module's formulas for time constant τ (s) over a step h (s); τ = 0: an ideal rotor."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    a = math.exp(-h / tau)
    return a, (tau / h) * (1.0 - a), (tau / (2.0 * h)) * (1.0 - a * a)


@njit(cache=True, _nrt=False)
def rotor_control_step(row: np.ndarray, command: np.ndarray, speed_out: np.ndarray) -> None:
    """At the start of a control step: push the clipped commands (N) into the delay ring, write each rotor's speed
    now (rad/s; NaN for a thrust_lag rotor) to `speed_out`, and restart the delivered-thrust sums."""
    n = command.shape[0]
    body = body_at(n)
    state = state_at(n)
    capacity = int(row[body + B_CAPACITY])
    if capacity > 0:
        index = int(row[state + 2 * n + 1])
        index = index + 1 if index + 1 < capacity else 0
        row[state + 2 * n + 1] = index
        ring = state + 2 * n + 2 + index * n
        for i in range(n):
            row[ring + i] = command[i]
    for i in range(n):
        speed_out[i] = row[state + i] if row[P_KIND * n + i] == SPEED else math.nan
        row[state + n + i] = 0.0
    row[state + 2 * n] = 0.0


@njit(cache=True, _nrt=False)
def rotor_physics_step(row: np.ndarray, command: np.ndarray, effectiveness: np.ndarray, offset: np.ndarray,
                       qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, ids: np.ndarray, qfrc: np.ndarray,
                       disturbance: np.ndarray) -> None:
    """One physics step of every rotor of one vehicle: advance the motor states exactly over h, set ctrl[ids[i]] to
    the thrust rotor i delivers on average over the step (Λᵢ · the motor's mean thrust + offsetᵢ, within the force
    range: MuJoCo's actuators have unit gain), add it to the row's sums, and, when the vehicle has aerodynamic
    terms, write qfrc (the free joint's 6 dofs of qfrc_applied: world force, body torque) = the disturbance (world
    wrench, 6, or 9 with the wind velocity at 6:9) + the rotors' and the body's aerodynamic wrench (MuJoCo's
    xfrc_applied would cost a Jacobian per RK4 stage). effectiveness, offset: the fault stage's Λ and thrust
    offsets (N each)."""
    n = command.shape[0]
    geometry, body, faults, state = geometry_at(n), body_at(n), faults_at(n), state_at(n)
    h = row[body + B_STEP]
    capacity = int(row[body + B_CAPACITY])
    extras = row[body + B_EXTRAS] != 0.0
    battery = row[body + B_BATTERY_ENERGY]
    sag, power, cut = 1.0, 0.0, False
    if battery > 0.0:  # the voltage falls linearly with the energy drawn; the speed limit with the voltage
        full, empty = row[body + B_VOLTAGE_FULL], row[body + B_VOLTAGE_EMPTY]
        voltage = max(full - (full - empty) * row[body + B_DRAWN] / battery, empty)
        sag = voltage / full
        cut = row[body + B_DRAWN] >= battery  # empty: the ESCs cut the motors
        if cut and row[body + B_EMPTY] == 0.0:
            row[body + B_EMPTY] = 1.0
    if extras:
        # attitude R (body → world) from the quaternion, the body-frame air velocity and body rates
        w, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
        r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - w * qz), 2.0 * (qx * qz + w * qy)
        r10, r11, r12 = 2.0 * (qx * qy + w * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - w * qx)
        r20, r21, r22 = 2.0 * (qx * qz - w * qy), 2.0 * (qy * qz + w * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        wind0 = disturbance[6] if disturbance.shape[0] >= 9 else 0.0
        wind1 = disturbance[7] if disturbance.shape[0] >= 9 else 0.0
        wind2 = disturbance[8] if disturbance.shape[0] >= 9 else 0.0
        ax, ay, az = qvel[0] - wind0, qvel[1] - wind1, qvel[2] - wind2
        vbx = r00 * ax + r10 * ay + r20 * az
        vby = r01 * ax + r11 * ay + r21 * az
        vbz = r02 * ax + r12 * ay + r22 * az
        ox, oy, oz = qvel[3], qvel[4], qvel[5]
        fx = -row[body + B_DRAG_LINEAR] * vbx - row[body + B_DRAG_QUADRATIC] * abs(vbx) * vbx
        fy = -row[body + B_DRAG_LINEAR + 1] * vby - row[body + B_DRAG_QUADRATIC + 1] * abs(vby) * vby
        fz = -row[body + B_DRAG_LINEAR + 2] * vbz - row[body + B_DRAG_QUADRATIC + 2] * abs(vbz) * vbz
        mx, my, mz = 0.0, 0.0, 0.0
        ground = row[body + B_GROUND] != 0.0
    for i in range(n):
        f = faults + MOTOR_FAULTS * i
        c = command[i]
        delay = int(row[f + F_DELAY])
        if delay > 0 and capacity > 0:
            index = int(row[state + 2 * n + 1]) - min(delay, capacity - 1)
            if index < 0:
                index += capacity
            c = row[state + 2 * n + 2 + index * n + i]
        kind = row[P_KIND * n + i]
        x = row[state + i]
        hold = row[f + F_HOLD]
        if hold == 2.0:
            x = row[f + F_HOLD_VALUE]
        off = row[f + F_OFF] != 0.0
        if kind == SPEED:
            kt = row[P_KT * n + i]
            off = off or cut
            if off:
                target = 0.0
            else:
                target = math.sqrt(c / kt) if c > 0.0 else 0.0
                target = min(max(target, row[P_SPEED_MIN * n + i]), row[P_SPEED_MAX * n + i] * sag)
        else:
            target = 0.0 if off else c
        tau, a, m1, m2, e = 0.0, 0.0, 0.0, 0.0, 0.0
        if hold != 0.0:
            new, mean, mean_square = x, x, x * x
        else:
            factor = row[f + F_TAU_FACTOR]
            up = target > x
            tau = row[(P_TAU_UP if up else P_TAU_DOWN) * n + i] * factor
            if factor == 1.0:
                if up:
                    a, m1, m2 = row[P_A_UP * n + i], row[P_M1_UP * n + i], row[P_M2_UP * n + i]
                else:
                    a, m1, m2 = row[P_A_DOWN * n + i], row[P_M1_DOWN * n + i], row[P_M2_DOWN * n + i]
            else:
                a, m1, m2 = step_factors(tau, h)
            e = x - target
            new = target + e * a
            mean = target + e * m1
            mean_square = target * target + 2.0 * target * e * m1 + e * e * m2
        row[state + i] = new
        scale = effectiveness[i]
        if battery > 0.0 and kind == SPEED and not off:
            # the shaft power: the propeller's drag torque Λ c k_Q ω² times ω, its exact mean over the step (a
            # motor switched off draws nothing while it coasts)
            m3 = (tau / (3.0 * h)) * (1.0 - a * a * a)
            mean_cube = x * x * x if hold else (target * target * target + 3.0 * target * target * e * m1
                                                + 3.0 * target * e * e * m2 + e * e * e * m3)
            power += scale * row[f + F_TORQUE] * abs(row[P_TORQUE * n + i]) * row[P_KT * n + i] * mean_cube
        thrust = row[P_KT * n + i] * mean_square if kind == SPEED else mean
        thrust = min(max(thrust, row[P_CTRL_MIN * n + i]), row[P_CTRL_MAX * n + i])
        delivered = min(max(scale * thrust + offset[i], row[P_FORCE_MIN * n + i]), row[P_FORCE_MAX * n + i])
        ctrl[ids[i]] = delivered
        row[state + n + i] += delivered
        if extras:
            px, py, pz = row[geometry + 3 * i], row[geometry + 3 * i + 1], row[geometry + 3 * i + 2]
            axis = geometry + 3 * n + 3 * i
            ux, uy, uz = row[axis], row[axis + 1], row[axis + 2]
            extra_x, extra_y, extra_z = 0.0, 0.0, 0.0  # force at the hub, body frame
            torque_factor = row[f + F_TORQUE]
            if torque_factor != 1.0:  # the drag torque apart from the thrust's scaling (a damaged propeller)
                extra = (torque_factor - 1.0) * delivered * row[P_TORQUE * n + i]
                mx += extra * ux
                my += extra * uy
                mz += extra * uz
            if ground:
                z = qpos[2] + r20 * px + r21 * py + r22 * pz
                radius = row[P_RADIUS * n + i]
                z = max(z, GROUND_MIN_HEIGHT * radius)
                ratio = radius / (4.0 * z)
                boost = delivered * (1.0 / (1.0 - ratio * ratio) - 1.0)
                extra_x += boost * ux
                extra_y += boost * uy
                extra_z += boost * uz
            if kind == SPEED:
                drag, roll = row[P_DRAG * n + i], row[P_ROLL * n + i]
                if drag != 0.0 or roll != 0.0:
                    # hub air velocity in the body frame, its part across the axis
                    hx = vbx + oy * pz - oz * py
                    hy = vby + oz * px - ox * pz
                    hz = vbz + ox * py - oy * px
                    along = hx * ux + hy * uy + hz * uz
                    qx_, qy_, qz_ = hx - along * ux, hy - along * uy, hz - along * uz
                    level = abs(mean) * scale
                    extra_x -= drag * level * qx_
                    extra_y -= drag * level * qy_
                    extra_z -= drag * level * qz_
                    mx -= roll * level * qx_
                    my -= roll * level * qy_
                    mz -= roll * level * qz_
                inertia = row[P_INERTIA * n + i] * scale  # the propeller's inertia goes with it (Λ)
                if inertia != 0.0:
                    spin = row[P_SPIN * n + i]
                    momentum = spin * inertia * mean  # the rotor's spin angular momentum along its axis (mean)
                    acceleration = spin * inertia * (new - x) / h
                    # reaction of the spin's acceleration, and −Ω × h_rotor
                    mx -= acceleration * ux + (oy * uz - oz * uy) * momentum
                    my -= acceleration * uy + (oz * ux - ox * uz) * momentum
                    mz -= acceleration * uz + (ox * uy - oy * ux) * momentum
            fx += extra_x
            fy += extra_y
            fz += extra_z
            mx += py * extra_z - pz * extra_y
            my += pz * extra_x - px * extra_z
            mz += px * extra_y - py * extra_x
    row[state + 2 * n] += 1.0
    if battery > 0.0:
        row[body + B_DRAWN] += h * power / row[body + B_EFFICIENCY]
    if extras:
        # the free joint's generalised forces: world force at the centre of mass (the body's origin), body torque
        tx, ty, tz = disturbance[3], disturbance[4], disturbance[5]
        qfrc[0] = disturbance[0] + r00 * fx + r01 * fy + r02 * fz
        qfrc[1] = disturbance[1] + r10 * fx + r11 * fy + r12 * fz
        qfrc[2] = disturbance[2] + r20 * fx + r21 * fy + r22 * fz
        qfrc[3] = r00 * tx + r10 * ty + r20 * tz + mx
        qfrc[4] = r01 * tx + r11 * ty + r21 * tz + my
        qfrc[5] = r02 * tx + r12 * ty + r22 * tz + mz


@njit(cache=True, _nrt=False)
def speed_feedback(row: np.ndarray, feedback: np.ndarray) -> None:
    """The rotors' true speeds as the rotor-speed feedback (hexarotor.engine.layout: N speeds in rad/s, NaN for a
    thrust-lag rotor, then the source, FEEDBACK_TRUE when a rotor has a speed and FEEDBACK_NONE when none has,
    and the age, 0), for the sensor models that hand the controllers the true state."""
    n = feedback.shape[0] - FEEDBACK_EXTRAS
    state = state_at(n)
    source = FEEDBACK_NONE
    for i in range(n):
        if row[P_KIND * n + i] == SPEED:
            feedback[i] = row[state + i]
            source = FEEDBACK_TRUE
        else:
            feedback[i] = math.nan
    feedback[n] = source
    feedback[n + 1] = 0.0


@njit(cache=True, _nrt=False)
def delivered_mean(row: np.ndarray, out: np.ndarray) -> None:
    """The delivered thrust of each rotor (N) averaged over the physics steps since the control step began."""
    n = out.shape[0]
    state = state_at(n)
    count = row[state + 2 * n]
    for i in range(n):
        out[i] = row[state + n + i] / count if count > 0.0 else 0.0


def motor_fault_defaults(rotors: int) -> np.ndarray:
    """The motor-fault section of a healthy vehicle."""
    section = np.zeros((rotors, MOTOR_FAULTS))
    section[:, F_TAU_FACTOR] = 1.0
    section[:, F_TORQUE] = 1.0
    return section.ravel()


@dataclass(frozen=True)
class RotorPhysics:
    """The motor and aerodynamic parameters of a vehicle's N rotors (arrays of N; SI) and of its body: what the
    rotor stage integrates. motor: 0 thrust_lag, 1 speed (MOTORS). For a thrust_lag rotor τ_up = τ_down = its lag
    and k_T = 0. torque_ratio: k_Q/k_T (m); spin: +1 ccw, −1 cw. positions, axes: N×3, body frame, from the centre
    of mass. drag_linear (N·s/m), drag_quadratic (N·s²/m²): body axes."""

    motor: np.ndarray
    time_constant_up: np.ndarray
    time_constant_down: np.ndarray
    thrust_coefficient: np.ndarray
    speed_min: np.ndarray
    speed_max: np.ndarray
    rotor_inertia: np.ndarray
    rotor_drag_coefficient: np.ndarray
    rolling_moment_coefficient: np.ndarray
    propeller_radius: np.ndarray
    torque_ratio: np.ndarray
    spin: np.ndarray
    positions: np.ndarray
    axes: np.ndarray
    drag_linear: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drag_quadratic: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ground_effect: bool = False
    #: The battery: energy (J; 0: none), full and empty voltages (V), the motors' and ESCs' efficiency.
    battery_energy: float = 0.0
    voltage_full: float = 0.0
    voltage_empty: float = 0.0
    efficiency: float = 1.0

    @property
    def rotor_count(self) -> int:
        return int(self.motor.size)

    @property
    def speed_rotors(self) -> np.ndarray:
        """True for each rotor with the rotor-speed motor."""
        return self.motor == SPEED

    @property
    def aerodynamic(self) -> bool:
        """True when some aerodynamic or inertial term is on (the stage then writes the free joint's qfrc_applied)."""
        speed = self.speed_rotors
        return bool(np.any(self.drag_linear) or np.any(self.drag_quadratic) or self.ground_effect
                    or np.any(speed & (self.rotor_inertia > 0.0)) or np.any(speed & (self.rotor_drag_coefficient > 0.0))
                    or np.any(speed & (self.rolling_moment_coefficient > 0.0)))

    def motor_time_constants(self) -> np.ndarray:
        """One lag per rotor for the estimators' motor models (s): the thrust lag's τ, or the mean of τ_up and
        τ_down (small changes of ω around a speed lag with τ in thrust too)."""
        return 0.5 * (self.time_constant_up + self.time_constant_down)

    def speed_of_thrust(self, thrust: np.ndarray) -> np.ndarray:
        """ω = √(f / k_T) within the speed limits (rad/s) for the speed rotors; NaN for the others."""
        thrust = np.asarray(thrust, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            speed = np.sqrt(np.maximum(thrust, 0.0) / self.thrust_coefficient)
        return np.where(self.speed_rotors, np.clip(speed, self.speed_min, self.speed_max), np.nan)

    def row(self, step: float, thrust_min: np.ndarray, thrust_max: np.ndarray, initial_thrust: np.ndarray,
            delay_capacity: int = 0, aerodynamic: bool | None = None) -> np.ndarray:
        """The stage's row for physics step `step` (s), the commanded-thrust range (N, ±inf unlimited), the motors
        starting at `initial_thrust` (N) and a delay ring of `delay_capacity` control steps. `aerodynamic` True
        forces the qfrc path (a fault that needs it: a damaged propeller's torque)."""
        n = self.rotor_count
        row = np.zeros(row_size(n, delay_capacity))
        per = row[: PER_ROTOR * n].reshape(PER_ROTOR, n)
        per[P_KIND], per[P_TAU_UP], per[P_TAU_DOWN] = self.motor, self.time_constant_up, self.time_constant_down
        per[P_KT], per[P_SPEED_MIN], per[P_SPEED_MAX] = self.thrust_coefficient, self.speed_min, self.speed_max
        per[P_INERTIA], per[P_DRAG] = self.rotor_inertia, self.rotor_drag_coefficient
        per[P_ROLL], per[P_RADIUS] = self.rolling_moment_coefficient, self.propeller_radius
        per[P_TORQUE] = -self.spin * self.torque_ratio
        per[P_SPIN] = self.spin
        # MuJoCo's ctrlrange and forcerange (the builder's): the commanded range widened to include 0
        limited = np.isfinite(thrust_min) & np.isfinite(thrust_max)
        per[P_FORCE_MIN] = np.where(limited, np.minimum(thrust_min, 0.0), -np.inf)
        per[P_FORCE_MAX] = np.where(limited, np.maximum(thrust_max, 0.0), np.inf)
        per[P_CTRL_MIN], per[P_CTRL_MAX] = per[P_FORCE_MIN], per[P_FORCE_MAX]
        for i in range(n):
            per[P_A_UP, i], per[P_M1_UP, i], per[P_M2_UP, i] = step_factors(float(self.time_constant_up[i]), step)
            per[P_A_DOWN, i], per[P_M1_DOWN, i], per[P_M2_DOWN, i] = step_factors(float(self.time_constant_down[i]),
                                                                                  step)
        geometry = geometry_at(n)
        row[geometry:geometry + 3 * n] = np.asarray(self.positions, dtype=float).ravel()
        row[geometry + 3 * n:geometry + 6 * n] = np.asarray(self.axes, dtype=float).ravel()
        body = body_at(n)
        row[body + B_DRAG_LINEAR:body + B_DRAG_LINEAR + 3] = self.drag_linear
        row[body + B_DRAG_QUADRATIC:body + B_DRAG_QUADRATIC + 3] = self.drag_quadratic
        row[body + B_GROUND] = 1.0 if self.ground_effect else 0.0
        row[body + B_EXTRAS] = 1.0 if (self.aerodynamic if aerodynamic is None else aerodynamic) else 0.0
        row[body + B_STEP] = step
        row[body + B_CAPACITY] = delay_capacity
        row[body + B_BATTERY_ENERGY] = self.battery_energy
        row[body + B_VOLTAGE_FULL], row[body + B_VOLTAGE_EMPTY] = self.voltage_full, self.voltage_empty
        row[body + B_EFFICIENCY] = self.efficiency
        row[faults_at(n):state_at(n)] = motor_fault_defaults(n)
        initial = np.clip(np.asarray(initial_thrust, dtype=float), thrust_min, thrust_max)
        state = state_at(n)
        row[state:state + n] = np.where(self.speed_rotors, self.speed_of_thrust(initial), initial)
        ring = state + 2 * n + 2
        for slot in range(delay_capacity):  # a delayed rotor's past commands: the initial thrust
            row[ring + slot * n:ring + (slot + 1) * n] = initial
        return row

    @classmethod
    def ideal(cls, positions: np.ndarray, axes: np.ndarray, torque_ratio: np.ndarray, spin: np.ndarray,
              time_constants: np.ndarray) -> "RotorPhysics":
        """Thrust-lag rotors with the given lags (s; 0: ideal) and nothing else."""
        n = len(torque_ratio)
        zeros = np.zeros(n)
        lags = np.broadcast_to(np.asarray(time_constants, dtype=float), (n,)).copy()
        return cls(np.zeros(n), lags, lags.copy(), zeros, zeros, zeros, zeros, zeros, zeros, np.full(n, 0.1),
                   np.asarray(torque_ratio, dtype=float), np.asarray(spin, dtype=float), np.asarray(positions),
                   np.asarray(axes))
