"""IMU parts with their datasheet values (`[sensors.imu] part = "NAME"`): each key a scenario leaves out takes the
part's value. White-noise densities, ranges and resolutions are the datasheets'; the bias random walks are not
datasheet figures (neither datasheet gives one) but the order of magnitude that Kalibr calibrations of these MEMS
classes report, and are marked so. The turn-on bias is left at zero: a datasheet gives its range (BMI088 gyro
±1 °/s, accel ±20 mg), not a value; set `turn_on_bias` to fly one.

- Bosch BMI088 (datasheet BST-BMI088-DS001, rev. 1.3–1.4): ranges ±2000 °/s and ±24 g, 16-bit output (the
  datasheet's register tables); gyroscope noise density 0.014 °/s/√Hz (its typical value, as Bosch's application
  engineers quote it); accelerometer 175 µg/√Hz, the typical x/y value as we read it (z is higher): check it
  against your datasheet revision before relying on it.
- TDK InvenSense ICM-42688-P (datasheet DS-000347, v1.7): gyroscope 2.8 mdps/√Hz, accelerometer 70 µg/√Hz, ranges
  ±2000 °/s and ±16 g (its first page), 16-bit register output.
"""

import math

#: g in the datasheets' units (m/s² per g).
STANDARD_GRAVITY = 9.80665
_DEG = math.pi / 180.0
_GYRO_RANGE = 2000.0 * _DEG  # rad/s
_BITS = 2 ** 15  # a signed 16-bit reading: range / 2¹⁵ per count

#: Part name → its ImuErrors keys (SI units) and where each came from.
IMU_PARTS: dict[str, dict[str, float]] = {
    "ideal": {},
    "bmi088": {
        "gyroscope_noise_density": 0.014 * _DEG,
        "accelerometer_noise_density": 175e-6 * STANDARD_GRAVITY,
        "gyroscope_random_walk": 4.0e-5,  # typical of the class (not a datasheet value)
        "accelerometer_random_walk": 4.0e-4,  # typical of the class (not a datasheet value)
        "gyroscope_range": _GYRO_RANGE,
        "accelerometer_range": 24.0 * STANDARD_GRAVITY,
        "gyroscope_resolution": _GYRO_RANGE / _BITS,
        "accelerometer_resolution": 24.0 * STANDARD_GRAVITY / _BITS,
    },
    "icm42688p": {
        "gyroscope_noise_density": 0.0028 * _DEG,
        "accelerometer_noise_density": 70e-6 * STANDARD_GRAVITY,
        "gyroscope_random_walk": 2.0e-5,  # typical of the class (not a datasheet value)
        "accelerometer_random_walk": 2.0e-4,  # typical of the class (not a datasheet value)
        "gyroscope_range": _GYRO_RANGE,
        "accelerometer_range": 16.0 * STANDARD_GRAVITY,
        "gyroscope_resolution": _GYRO_RANGE / _BITS,
        "accelerometer_resolution": 16.0 * STANDARD_GRAVITY / _BITS,
    },
}
