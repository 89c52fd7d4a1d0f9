"""``view(a, start, n)``: the array ``a[start:start + n]`` without a slice's bounds logic.

The generated right-hand side hands every kernel five views into the system's arrays
(parameters, states, derivatives, inputs, outputs). A Python slice normalises negative and
out-of-range bounds on each call; the index table (``ixtable.py``) already holds valid,
non-negative offsets, so a view needs only the new data pointer and length. Compiled without
reference counting (like the rhs), the view borrows the parent's memory and never outlives
the call it is passed to.
"""
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


@intrinsic
def view(typingctx, a, start, n):
    """1-D view ``a[start:start + n]`` (no checks: 0 <= start, start + n <= a.size)."""
    if not (isinstance(a, types.Array) and a.ndim == 1 and isinstance(start, types.Integer)
            and isinstance(n, types.Integer)):
        return None
    sig = a(a, start, n)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        src = make_array(aryty)(context, builder, args[0])
        out = make_array(aryty)(context, builder)
        intp = context.get_value_type(types.intp)
        first = builder.sext(args[1], intp) if args[1].type.width < intp.width else args[1]
        count = builder.sext(args[2], intp) if args[2].type.width < intp.width else args[2]
        stride = cgutils.unpack_tuple(builder, src.strides, 1)[0]
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(
            context.get_data_type(aryty.dtype)))
        # data + start * stride (bytes), through i8* so that any stride is right
        base = builder.bitcast(src.data, cgutils.voidptr_t)
        data = builder.gep(base, [builder.mul(first, stride)])
        populate_array(out, data=builder.bitcast(data, src.data.type),
                       shape=cgutils.pack_array(builder, [count]),
                       strides=cgutils.pack_array(builder, [stride]),
                       itemsize=itemsize, meminfo=src.meminfo, parent=src.parent)
        result = out._getvalue()
        if context.enable_nrt:
            context.nrt.incref(builder, aryty, result)
        return result

    return sig, codegen
