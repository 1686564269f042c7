"""Arrays from addresses inside numba: what a C function run on MuJoCo's threads (`mjb_apply` hands it one pointer)
needs to reach the engine's arrays."""

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


@intrinsic
def pointer(typingctx, address):
    """The address (an integer) as a void pointer, for numba.carray."""
    if not isinstance(address, types.Integer):
        return None

    def codegen(context, builder, signature, arguments):
        return builder.inttoptr(arguments[0], ir.IntType(8).as_pointer())

    return types.voidptr(address), codegen


def address_of(array, name: str) -> int:
    """The address of a C-contiguous array's first element (ValueError naming it otherwise)."""
    if not array.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous to be reached by its address")
    return array.ctypes.data
