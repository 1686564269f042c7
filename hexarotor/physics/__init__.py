"""What acts on the vehicle besides its controller: thrust limits between allocator and MuJoCo (actuation), wind and
other disturbances, sensor models, and the state read out of MuJoCo (ZYX Euler angles, the initial state)."""
