"""Control laws and control allocators for the tilted hexarotor.

Nothing here imports MuJoCo or the testbed: a controller maps a measured state and a reference to a desired
body wrench W_des = [F; M] (body frame, N and N·m about the centre of mass) and an adaptation signal ξ; an
allocator maps (W_des, ξ) to rotor thrust commands (N). The equations are in docs/equations.md.
"""

from .allocation import AdaptiveAllocator, Allocator, NominalAllocator, OracleAllocator
from .backstepping import BacksteppingController, BacksteppingGains

__all__ = [
    "AdaptiveAllocator",
    "Allocator",
    "BacksteppingController",
    "BacksteppingGains",
    "NominalAllocator",
    "OracleAllocator",
]
