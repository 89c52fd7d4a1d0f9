"""The decorator of compiled block code: kernels and the helpers they call.

``@jit`` is numba's ``njit`` with the three settings every kernel needs:

- ``cache=True``: compiled once per machine, loaded from numba's on-disk cache after that;
- ``error_model="numpy"``: a float division by zero gives inf/nan instead of raising; with
  numba's default (Python) error model a call that *might* raise costs ~30-100x more;
- ``_nrt=False``: no reference counting of arrays. Kernels only read and write the views
  into the system's arrays that the rhs hands them (the caller owns that memory); numba's
  atomic reference counts on every array argument were most of the cost of a call. Such a
  function must not allocate arrays (``np.empty`` and friends fail to compile) or return one.

Plugin blocks should use it too (``from rattle.core.jit import jit``); a kernel compiled
with plain ``njit`` works, only slower.
"""
from numba import njit

jit = njit(cache=True, error_model="numpy", _nrt=False)

#: for a scalar helper that Python code also calls element-wise on whole arrays (numba then
#: allocates the result, which needs reference counting); from a kernel it costs the same
jit_nrt = njit(cache=True, error_model="numpy")
