"""Index layout of the flat arrays the controllers exchange with their caller (all SI, radians).

A flat float64 array per quantity keeps the numba kernels free of Python objects; these slices name its parts.
"""

# Measured state, 12 values.
POSITION = slice(0, 3)  # world frame, m
VELOCITY = slice(3, 6)  # world frame, m/s
ATTITUDE = slice(6, 9)  # ZYX Euler angles (roll, pitch, yaw), rad
ANGULAR_VELOCITY = slice(9, 12)  # body frame, rad/s
STATE_SIZE = 12

# Reference, 18 values: position X_d, Ẋ_d, Ẍ_d (world) and attitude η_d, η̇_d, η̈_d.
REF_POSITION = slice(0, 3)
REF_VELOCITY = slice(3, 6)
REF_ACCELERATION = slice(6, 9)
REF_ATTITUDE = slice(9, 12)
REF_ATTITUDE_RATE = slice(12, 15)
REF_ATTITUDE_ACCELERATION = slice(15, 18)
REFERENCE_SIZE = 18

# Tracking errors, 12 values (desired − actual): e_x, e₁ = u₁ − v, e_η, e₂ = u₂ − ω.
ERR_POSITION = slice(0, 3)
ERR_VELOCITY = slice(3, 6)
ERR_ATTITUDE = slice(6, 9)
ERR_ANGULAR_VELOCITY = slice(9, 12)
ERRORS_SIZE = 12
