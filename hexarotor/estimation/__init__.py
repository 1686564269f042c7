"""State estimation in the engine's kernel: the error-state Kalman filter the onboard sensors feed."""
