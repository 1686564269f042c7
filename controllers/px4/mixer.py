"""PX4's multirotor mixer, release v1.12.3: `src/lib/mixer/MultirotorMixer/MultirotorMixer.cpp` (airmode off, roll
and pitch, or roll, pitch and yaw; the thrust model `THR_MDL_FAC`), and the output mapping of
`src/lib/output_limit/output_limit.cpp` (armed: [-1, 1] → [PWM_MAIN_MIN, PWM_MAIN_MAX] µs).

A rotor's row holds its roll, pitch, yaw and thrust scales (the normalised geometry PX4 generates from the
airframe's `.toml` geometry: `geometries`). The mixer adds the controls (actuator_controls_0: roll, pitch, yaw in
[-1, 1], thrust in [0, 1]) through those scales and removes saturation in PX4's order: without airmode it only
reduces thrust, then gives up roll, then pitch, and mixes yaw last, which may give up yaw and then thrust.
"""

import math

import numpy as np
from numba import njit

#: A rotor's scales, in this order (the row is N × 4, rotor-major).
ROLL, PITCH, YAW, THRUST = range(4)
#: MC_AIRMODE.
AIRMODE_DISABLED, AIRMODE_ROLL_PITCH, AIRMODE_ROLL_PITCH_YAW = 0, 1, 2
FLT_EPSILON = 1.1920929e-07
#: The mixer's saturation flags (MultirotorMixer::saturation_status, without `valid`), in this order; the rate
#: controller reads the first six (hexarotor.controllers.px4.rate_control).
SAT_ROLL_POS, SAT_PITCH_POS, SAT_YAW_POS, SAT_ROLL_NEG, SAT_PITCH_NEG, SAT_YAW_NEG = range(6)
SAT_THRUST_POS, SAT_THRUST_NEG, SAT_MOTOR_POS, SAT_MOTOR_NEG = range(6, 10)
SATURATION_SIZE = 10


@njit(cache=True, _nrt=False)
def _desaturation_gain(vector: np.ndarray, outputs: np.ndarray, saturation: np.ndarray, low: float,
                       high: float) -> float:
    """compute_desaturation_gain: the k that moves the outputs most into [low, high] along `vector`."""
    k_min = 0.0
    k_max = 0.0
    for i in range(outputs.shape[0]):
        if abs(vector[i]) < FLT_EPSILON:
            continue
        if outputs[i] < low:
            k = (low - outputs[i]) / vector[i]
            k_min = min(k_min, k)
            k_max = max(k_max, k)
            saturation[SAT_MOTOR_NEG] = 1.0
        if outputs[i] > high:
            k = (high - outputs[i]) / vector[i]
            k_min = min(k_min, k)
            k_max = max(k_max, k)
            saturation[SAT_MOTOR_POS] = 1.0
    return k_min + k_max


@njit(cache=True, _nrt=False)
def _minimize_saturation(vector: np.ndarray, outputs: np.ndarray, saturation: np.ndarray, low: float = 0.0,
                         high: float = 1.0, reduce_only: bool = False) -> None:
    """minimize_saturation: move along `vector` by the desaturation gain, then by half the gain left."""
    k1 = _desaturation_gain(vector, outputs, saturation, low, high)
    if reduce_only and k1 > 0.0:
        return
    for i in range(outputs.shape[0]):
        outputs[i] += k1 * vector[i]
    k2 = 0.5 * _desaturation_gain(vector, outputs, saturation, low, high)
    for i in range(outputs.shape[0]):
        outputs[i] += k2 * vector[i]


@njit(cache=True, _nrt=False)
def _mix_yaw(yaw: float, rotors: np.ndarray, outputs: np.ndarray, saturation: np.ndarray,
             vector: np.ndarray) -> None:
    """mix_yaw: add yaw, give up yaw (up to 1.15 at full thrust), then reduce thrust only."""
    n = outputs.shape[0]
    for i in range(n):
        outputs[i] += yaw * rotors[4 * i + YAW]
        vector[i] = rotors[4 * i + YAW]
    _minimize_saturation(vector, outputs, saturation, 0.0, 1.15)
    for i in range(n):
        vector[i] = rotors[4 * i + THRUST]
    _minimize_saturation(vector, outputs, saturation, 0.0, 1.0, True)


@njit(cache=True, _nrt=False)
def mix(controls: np.ndarray, rotors: np.ndarray, airmode: int, thrust_factor: float, outputs: np.ndarray,
        saturation: np.ndarray, vector: np.ndarray) -> None:
    """MultirotorMixer::mix: outputs (N) in [-1, 1] from controls (roll, pitch, yaw, thrust), the rotor rows
    (N × 4 flat), MC_AIRMODE and THR_MDL_FAC; `saturation` (SATURATION_SIZE) gets the flags, `vector` (N) is
    scratch. No slew-rate limit (MOT_SLEW_MAX 0, PX4's default)."""
    n = outputs.shape[0]
    roll = min(max(controls[0], -1.0), 1.0)
    pitch = min(max(controls[1], -1.0), 1.0)
    yaw = min(max(controls[2], -1.0), 1.0)
    thrust = min(max(controls[3], 0.0), 1.0)
    for i in range(SATURATION_SIZE):
        saturation[i] = 0.0
    for i in range(n):
        outputs[i] = roll * rotors[4 * i + ROLL] + pitch * rotors[4 * i + PITCH] + thrust * rotors[4 * i + THRUST]
        if airmode == AIRMODE_ROLL_PITCH_YAW:
            outputs[i] += yaw * rotors[4 * i + YAW]
        vector[i] = rotors[4 * i + THRUST]
    if airmode == AIRMODE_ROLL_PITCH:
        _minimize_saturation(vector, outputs, saturation)
        _mix_yaw(yaw, rotors, outputs, saturation, vector)
    elif airmode == AIRMODE_ROLL_PITCH_YAW:
        _minimize_saturation(vector, outputs, saturation)
        for i in range(n):
            vector[i] = rotors[4 * i + YAW]
        _minimize_saturation(vector, outputs, saturation)
    else:
        _minimize_saturation(vector, outputs, saturation, 0.0, 1.0, True)  # only reduce thrust
        for axis in (ROLL, PITCH):  # then give up roll, then pitch
            for i in range(n):
                vector[i] = rotors[4 * i + axis]
            _minimize_saturation(vector, outputs, saturation)
        _mix_yaw(yaw, rotors, outputs, saturation, vector)
    f = thrust_factor
    for i in range(n):
        if f > 0.0:  # thrust = (1 − f) u + f u²: the u that gives the mixed thrust
            outputs[i] = -(1.0 - f) / (2.0 * f) + math.sqrt((1.0 - f) * (1.0 - f) / (4.0 * f * f)
                                                             + (0.0 if outputs[i] < 0.0 else outputs[i] / f))
        outputs[i] = min(max(2.0 * outputs[i] - 1.0, -1.0), 1.0)
    for i in range(n):  # saturation against the static low limit (update_saturation_status)
        low = outputs[i] < -0.99
        low_roll_pitch = low and airmode == AIRMODE_DISABLED
        low_yaw = low and airmode != AIRMODE_ROLL_PITCH_YAW
        if low_roll_pitch:
            if rotors[4 * i + ROLL] > 0.0:
                saturation[SAT_ROLL_NEG] = 1.0
            elif rotors[4 * i + ROLL] < 0.0:
                saturation[SAT_ROLL_POS] = 1.0
            if rotors[4 * i + PITCH] > 0.0:
                saturation[SAT_PITCH_NEG] = 1.0
            elif rotors[4 * i + PITCH] < 0.0:
                saturation[SAT_PITCH_POS] = 1.0
            saturation[SAT_THRUST_POS] = 1.0
        if low_yaw:
            if rotors[4 * i + YAW] > 0.0:
                saturation[SAT_YAW_NEG] = 1.0
            elif rotors[4 * i + YAW] < 0.0:
                saturation[SAT_YAW_POS] = 1.0


@njit(cache=True, _nrt=False)
def pwm_outputs(outputs: np.ndarray, pwm_min: float, pwm_max: float, pwm_out: np.ndarray) -> None:
    """output_limit_calc, armed and past its ramp: [-1, 1] → PWM (µs), clamped to [pwm_min, pwm_max] and, as PX4
    stores it in a uint16_t, truncated to whole microseconds."""
    for i in range(outputs.shape[0]):
        value = outputs[i] * (pwm_max - pwm_min) / 2.0 + (pwm_max + pwm_min) / 2.0
        pwm_out[i] = math.floor(min(max(value, pwm_min), pwm_max))
