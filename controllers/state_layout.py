"""Index layout of the flat arrays the controllers exchange with their caller (all SI, radians).

A flat float64 array per quantity keeps the numba kernels free of Python objects; these slices name its parts.
"""

# Measured state, 12 values.
POSITION = slice(0, 3)  # world frame, m
VELOCITY = slice(3, 6)  # world frame, m/s
ATTITUDE = slice(6, 9)  # ZYX Euler angles (roll, pitch, yaw), rad
ANGULAR_VELOCITY = slice(9, 12)  # body frame, rad/s
STATE_SIZE = 12

# Reference, 33 values: position X_d, Ẋ_d, Ẍ_d (world); the attitude as ZYX Euler angles η_d, η̇_d, η̈_d; the same
# attitude as a rotation R_d (body to world, row-major), body rate Ω_d and its derivative Ω̇_d (body frame). Every
# attitude reference writes both forms; the rotation form has no singularity.
REF_POSITION = slice(0, 3)
REF_VELOCITY = slice(3, 6)
REF_ACCELERATION = slice(6, 9)
REF_ATTITUDE = slice(9, 12)
REF_ATTITUDE_RATE = slice(12, 15)
REF_ATTITUDE_ACCELERATION = slice(15, 18)
REF_ROTATION = slice(18, 27)
REF_BODY_RATE = slice(27, 30)
REF_BODY_ACCELERATION = slice(30, 33)
REFERENCE_SIZE = 33

# Tracking errors, 12 values: e_x = X_d − X, e₁ = u₁ − v, the attitude error (backstepping: e_η = η_d − η;
# geometric: e_R), e₂ = u₂ − ω.
ERR_POSITION = slice(0, 3)
ERR_VELOCITY = slice(3, 6)
ERR_ATTITUDE = slice(6, 9)
ERR_ANGULAR_VELOCITY = slice(9, 12)
ERRORS_SIZE = 12
