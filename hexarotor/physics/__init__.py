"""What acts on the vehicle besides its controller: thrust limits between allocator and motors (actuation), the
rotor stage (motors, rotor and body aerodynamics, faults on the motors: rotors), wind and other disturbances, sensor
models, and the state read out of MuJoCo (ZYX Euler angles, the initial state)."""
