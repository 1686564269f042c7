"""Package data: the vehicle and scene MJCF (shipped in the wheel as `hexarotor.models`)."""
