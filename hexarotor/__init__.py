"""hexarotor: a MuJoCo testbed for fault-tolerant flight control of a tilted, fully actuated hexarotor."""

__version__ = "0.1.0"
