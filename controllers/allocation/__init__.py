"""Control allocators: desired body wrench W_des (6) and adaptation signal ξ (6) → rotor thrusts λ (6, N)."""

from .adaptive import AdaptiveAllocator
from .base import Allocator
from .diagonal import DiagonalAdaptiveAllocator
from .nominal import NominalAllocator
from .oracle import OracleAllocator

__all__ = ["AdaptiveAllocator", "Allocator", "DiagonalAdaptiveAllocator", "NominalAllocator", "OracleAllocator"]
