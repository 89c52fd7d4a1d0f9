"""One evaluation of a model's compiled right-hand side at a state, from Python (for the
linearisations and the contact placement of :mod:`rattle.post`)."""
from ..core.abi import array_functions
from ..core.errors import ModelError


def rhs_at(lay, mod, t, y, p, dy, W0):
    """dy = f(t, y) with parameters p, from a copy of the work vector W0; returns that W
    (the outputs at y). A block whose kernel raised is named in a ModelError."""
    W = W0.copy()
    dy[:] = 0.0
    array_functions(mod)[0](t, y, p, dy, W, lay.ix)
    check_kernels(lay, W)
    return W


def check_kernels(lay, W):
    """A kernel that raised left its number in W's last slot (numba's C wrapper only prints
    the exception): name its block."""
    if W[-1] != 0.0:
        kb = lay.kernels[int(W[-1]) - 1]
        raise ModelError(f"block {kb.name!r} failed at the operating point", lay.model.file,
                         kb.spec.line, f"blocks.{kb.name}")
