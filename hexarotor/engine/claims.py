"""Blocks of a batch's vehicles claimed one at a time by the threads that step them, with an atomic compare-and-swap.

A claim word (an int64 array element) holds the step's ticket and the next unclaimed block: ticket · 2^TICKET_SHIFT
+ block. A thread claims a block by swapping the word for the next one; it claims nothing once the blocks are used
up or the word holds another step's ticket, so a thread that wakes late, after its step was done by the others, or
during a later step, never touches a vehicle. Which thread steps a vehicle does not change its result: each vehicle
reads and writes only its own rows.
"""

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: Bits of the claim word that count blocks (a batch has fewer than 2^24 blocks); the ticket is above them.
TICKET_SHIFT = 24
BLOCK_MASK = (1 << TICKET_SHIFT) - 1


@intrinsic
def _compare_and_swap(typingctx, array, index, expected, new):
    """array[index] = new if it equals expected, atomically (sequentially consistent); returns the old value."""
    if not (isinstance(array, types.Array) and array.dtype == types.int64):
        return None
    signature = types.int64(array, types.intp, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        values, position, old, value = args
        pointer = cgutils.get_item_pointer(context, builder, sig.args[0],
                                           context.make_array(sig.args[0])(context, builder, values), [position])
        swapped = builder.cmpxchg(pointer, old, value, "seq_cst", "seq_cst")
        return builder.extract_value(swapped, 0)

    return signature, codegen


@intrinsic
def _load(typingctx, array, index):
    """array[index], read atomically (sequentially consistent)."""
    if not (isinstance(array, types.Array) and array.dtype == types.int64):
        return None
    signature = types.int64(array, types.intp)

    def codegen(context, builder, sig, args):
        values, position = args
        pointer = cgutils.get_item_pointer(context, builder, sig.args[0],
                                           context.make_array(sig.args[0])(context, builder, values), [position])
        loaded = builder.load_atomic(pointer, "seq_cst", 8)
        return loaded if isinstance(loaded.type, ir.IntType) else builder.bitcast(loaded, ir.IntType(64))

    return signature, codegen


@njit(cache=True, _nrt=False)
def block_count(vehicles: int, size: int) -> int:
    """Blocks of `size` vehicles that cover `vehicles` (the last one may be short)."""
    return (vehicles + size - 1) // size


@njit(cache=True, nogil=True, _nrt=False)
def claim_block(claim: np.ndarray, ticket: int, blocks: int) -> int:
    """The next unclaimed block (0 … blocks − 1) of step `ticket` from claim[0], now claimed by the caller; −1 when
    every block is claimed or claim[0] holds another ticket."""
    while True:
        word = _load(claim, 0)
        if word >> TICKET_SHIFT != ticket:
            return -1
        block = word & BLOCK_MASK
        if block >= blocks:
            return -1
        if _compare_and_swap(claim, 0, word, word + 1) == word:
            return block


def claim_word(ticket: int) -> int:
    """The claim word of step `ticket` before any block is claimed (tickets start at 1: 0 is no step's word)."""
    return ticket << TICKET_SHIFT
