"""Package data: the shipped scenario files (shipped in the wheel as `hexarotor.scenarios`)."""
