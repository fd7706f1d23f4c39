"""A software prefetch for numba kernels: ``prefetch(array, index)`` asks the CPU to bring the
cache line holding ``array.flat[index]`` closer (LLVM's ``llvm.prefetch``: a read, kept in every
cache level), without waiting for it and without faulting on any address.

The wavefront's dome lookups read a lat-long probe's tables (tens of MB for a 1024 x 512
probe) at scattered places: issued a few vertices ahead, the loads overlap other vertices'
arithmetic instead of stalling on memory (:mod:`.wavefront`)."""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def prefetch(typingctx, ary, index):
    """Prefetch the element ``index`` of the C-contiguous array ``ary`` (flat index: any
    dimension, the address is ``data + index * itemsize``; out-of-range indices are harmless)."""
    if not isinstance(ary, types.Array) or not isinstance(index, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        aryty = sig.args[0]
        array = context.make_array(aryty)(context, builder, args[0])
        byte = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        offset = builder.mul(context.cast(builder, args[1], sig.args[1], types.intp),
                             context.get_constant(types.intp, context.get_abi_sizeof(
                                 context.get_data_type(aryty.dtype))))
        ptr = builder.gep(builder.bitcast(array.data, byte), [offset])
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [byte, i32, i32, i32]),
                                            "llvm.prefetch.p0i8")
        builder.call(fn, [ptr, i32(0), i32(3), i32(1)])          # read, keep in all levels, data cache
        return context.get_dummy_value()

    return types.void(ary, index), codegen
