"""An atomic counter for numba threads: pieces of work handed out as threads come free.

numba has no atomics on the CPU; ``fetch_add`` emits LLVM's ``atomicrmw add`` on one
element of an int64 array. Threads of a ``prange`` over workers take the next piece of a
walk with it (``threaded``), so a thread slowed down (a core lent to another process of
this shared machine, a piece heavier than its estimate) leaves its share to the others.
numba does not know that the intrinsic writes the array: in the function that runs the
``prange``, read the counter only through ``fetch_add`` (a plain read after the loop may be
folded to the value before it).
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def fetch_add(typingctx, counter, index, value):
    """``old = counter[index]; counter[index] += value`` as one atomic step (int64 array,
    sequentially consistent); returns old."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter, index, value)

    def codegen(context, builder, signature, args):
        arr_t, idx_t, val_t = signature.args
        arr, idx, val = args
        ary = context.make_array(arr_t)(context, builder, arr)
        idx = context.cast(builder, idx, idx_t, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, arr_t, ary, [idx])
        val = context.cast(builder, val, val_t, types.int64)
        return builder.atomic_rmw("add", ptr, val, "seq_cst")

    return sig, codegen
