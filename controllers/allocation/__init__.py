"""Control allocators: desired body wrench W_des (6) and adaptation signal ξ (6) → rotor thrusts λ (6, N)."""

from controllers.allocation.adaptive import AdaptiveAllocator
from controllers.allocation.base import Allocator
from controllers.allocation.nominal import NominalAllocator
from controllers.allocation.oracle import OracleAllocator

ALLOCATORS = ("nominal", "adaptive", "oracle")

__all__ = ["ALLOCATORS", "AdaptiveAllocator", "Allocator", "NominalAllocator", "OracleAllocator"]
