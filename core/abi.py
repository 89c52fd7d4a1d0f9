"""How the integration loop calls a model's compiled functions: through a pointer, with
the arrays passed as raw data pointers.

The loop is compiled once for every model (:mod:`rattle.core.loops`) and calls the model's
``rhs`` and ``clearances`` through their addresses. With arrays in the signature, numba
passes each array through such a call as a 7-word structure on the stack, which its C
wrapper copies again: on the two-inertia benchmark that was a quarter of the rhs's time
(stalled loads of the copied structures, `perf`). So the generated functions take data
pointers and rebuild their arrays with sizes that are literal constants of the generated
text (:func:`array_at`), and the loop passes :func:`address` of each array. The literal
sizes also let LLVM fold the slices of the generated code: the reference rhs now runs as
fast as the hand-written one.

- :data:`RHS_SIG` ``rhs(t, s, p, ds, W, ix)``: the state derivative ds of state s;
- :data:`CLEARANCES_SIG` ``clearances(t, s, p, W, ix, X, V, H)``: the relative
  displacement, its rate and the half gap of every clearance element;
- :func:`call_rhs`, :func:`call_clearances`: those calls from compiled code, with arrays;
- :func:`address` (an array's data pointer), :func:`array_at` (an array at a pointer),
  :func:`view_at` (part of it);
- :class:`Compiled`: a compiled function handed to the loop by its address;
- :func:`array_caller`, :func:`array_functions`: the same calls from Python, with NumPy
  arrays (dtype, contiguity, size and writability checked).
"""
import ctypes

import numpy as np
from numba import njit, types
from numba.core.types.function_type import FunctionType, WrapperAddressProtocol
from numba.extending import intrinsic

_f8 = types.float64
_pf = types.CPointer(types.float64)
_pi = types.CPointer(types.int64)

#: rhs(t, s, p, ds, W, ix), each array by its data pointer
RHS_SIG = types.void(_f8, _pf, _pf, _pf, _pf, _pi)
#: clearances(t, s, p, W, ix, X, V, H), each array by its data pointer
CLEARANCES_SIG = types.void(_f8, _pf, _pf, _pf, _pi, _pf, _pf, _pf)
RHS = FunctionType(RHS_SIG)
CLEARANCES = FunctionType(CLEARANCES_SIG)


@intrinsic
def address(typingctx, arr):
    """The data pointer of a contiguous array (typed: a pointer to its dtype)."""
    if not isinstance(arr, types.Array) or arr.layout != "C":
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(arr)(context, builder, args[0]).data

    return types.CPointer(arr.dtype)(arr), codegen


def _populate(context, builder, arrty, data, n):
    """A 1-D array of ``n`` items (an intp) at ``data``, without a memory owner."""
    from numba.np.arrayobj import populate_array

    ary = context.make_array(arrty)(context, builder)
    item = context.get_value_type(types.intp)(
        context.get_abi_sizeof(context.get_data_type(arrty.dtype)))
    populate_array(ary, data=data, shape=[n], strides=[item], itemsize=item, meminfo=None)
    return ary._getvalue()


@intrinsic
def array_at(typingctx, ptr, size):
    """The 1-D array of ``size`` items at a data pointer, owned by the caller (numba's own
    ``carray`` cannot be used without reference counting)."""
    if not isinstance(ptr, types.CPointer) or not isinstance(size, types.Integer):
        return None
    arrty = types.Array(ptr.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        data, n = args
        n = context.cast(builder, n, signature.args[1], types.intp)
        return _populate(context, builder, arrty, data, n)

    return arrty(ptr, size), codegen


@intrinsic
def view_at(typingctx, ptr, offset, size):
    """The 1-D array of ``size`` items from item ``offset`` of a data pointer: the slice
    ``array_at(ptr, n)[offset:offset + size]`` without the slice's bounds arithmetic, which
    numba lowers at every slice of a text (the kernel arguments of a generated rhs: 40 % of
    the reference rhs's compile) and LLVM then folds away."""
    if not (isinstance(ptr, types.CPointer) and isinstance(offset, types.Integer)
            and isinstance(size, types.Integer)):
        return None
    arrty = types.Array(ptr.dtype, 1, "C")

    def codegen(context, builder, signature, args):
        data, off, n = args
        off = context.cast(builder, off, signature.args[1], types.intp)
        n = context.cast(builder, n, signature.args[2], types.intp)
        return _populate(context, builder, arrty, builder.gep(data, [off]), n)

    return arrty(ptr, offset, size), codegen


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def call_rhs(rhs, t, s, p, ds, W, ix):
    rhs(t, address(s), address(p), address(ds), address(W), address(ix))


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def call_clearances(clearances, t, s, p, W, ix, X, V, H):
    clearances(t, address(s), address(p), address(W), address(ix), address(X), address(V),
               address(H))


class Compiled(WrapperAddressProtocol):
    """A compiled model function handed to the loop by its address, resolved once.

    Passing the numba dispatcher itself works too, but numba then looks the address up
    again at every call of the loop (about 0.4 ms: it dominated a sweep run's overhead)."""

    def __init__(self, dispatcher, sig):
        from numba.experimental.function_type import _get_wrapper_address

        self.dispatcher = dispatcher  # keeps the machine code alive
        self._sig = sig
        self._address = _get_wrapper_address(dispatcher, sig)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._sig


_CTYPES = {types.float64: ctypes.c_double, _pf: ctypes.c_void_p, _pi: ctypes.c_void_p}
_DTYPES = {_pf: np.float64, _pi: np.int64}


def array_caller(dispatcher, sig, sizes):
    """A Python function calling the compiled ``dispatcher`` with NumPy arrays.

    ``sizes`` gives the least length of each array argument (None: any); an array of
    another dtype, not contiguous or too short raises ValueError instead of corrupting
    memory."""
    compiled = Compiled(dispatcher, sig)
    cfunc = ctypes.CFUNCTYPE(None, *[_CTYPES[a] for a in sig.args])(compiled._address)
    kinds = list(sig.args)

    def call(*args):
        raw = []
        for k, (a, kind, size) in enumerate(zip(args, kinds, sizes)):
            if kind == _f8:
                raw.append(float(a))
                continue
            if (not isinstance(a, np.ndarray) or a.dtype != _DTYPES[kind]
                    or not a.flags.c_contiguous or not a.flags.writeable
                    or (size is not None and a.size < size)):
                raise ValueError(f"argument {k} of {dispatcher.__name__}: a contiguous, "
                                 f"writable {np.dtype(_DTYPES[kind]).name} array of at least "
                                 f"{size} items expected")
            raw.append(a.ctypes.data)
        cfunc(*raw)

    call.compiled = compiled  # keeps the machine code alive
    return call


def array_functions(module):
    """(rhs, clearances) of a compiled system module, callable from Python with arrays,
    made once per module."""
    calls = module.__dict__.get("_array_functions")
    if calls is None:
        n = {"s": module.NS, "p": module.NP, "W": module.NW, "ix": module.NIX,
             "c": module.NCL}
        calls = (array_caller(module.rhs, RHS_SIG, (None, n["s"], n["p"], n["s"], n["W"],
                                                    n["ix"])),
                 array_caller(module.clearances, CLEARANCES_SIG,
                              (None, n["s"], n["p"], n["W"], n["ix"], n["c"], n["c"],
                               n["c"])))
        module._array_functions = calls
    return calls
