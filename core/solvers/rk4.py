"""Classical fixed-step Runge-Kutta 4 with cubic Hermite dense output.

A template like ``dopri5.py`` (the loop module of method rk4). The step size is
fixed (``solver.step``); there is no error estimate.
"""
import numpy as np
from numba import njit

ADAPTIVE = False
ORDER = 4
NSTAGE_EVALS = 4
NK = 5
ND = 4
LAST = 4


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_step(rhs, t, y, h, p, W, ix, K, ytmp, ynew):
    """One RK4 step from (t, y) with K[0] = f(t, y); K[4] = f(t + h, ynew)."""
    n = y.size
    for i in range(n):
        ytmp[i] = y[i] + 0.5 * h * K[0, i]
    call_rhs(rhs, t + 0.5 * h, ytmp, p, K[1], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + 0.5 * h * K[1, i]
    call_rhs(rhs, t + 0.5 * h, ytmp, p, K[2], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + h * K[2, i]
    call_rhs(rhs, t + h, ytmp, p, K[3], W, ix)
    for i in range(n):
        ynew[i] = y[i] + h / 6.0 * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
    call_rhs(rhs, t + h, ynew, p, K[4], W, ix)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_error(h, K, i):
    """No error estimate: the step is fixed."""
    return 0.0


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_dense_prep(y, ynew, h, K, D):
    n = y.size
    for i in range(n):
        D[0, i] = y[i]
        D[1, i] = ynew[i]
        D[2, i] = h * K[0, i]
        D[3, i] = h * K[4, i]


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_dense(D, s, out):
    """Cubic Hermite interpolation between the step's end points."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    for i in range(out.size):
        out[i] = h00 * D[0, i] + h10 * D[2, i] + h01 * D[1, i] + h11 * D[3, i]
