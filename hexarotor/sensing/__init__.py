"""What the vehicle measures: the IMU model, IMU parts, and the onboard sensor suite the engine samples."""
