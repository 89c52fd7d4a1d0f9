"""Dormand-Prince 5(4) stepper with Hairer's 4th-order dense output (``contd5``).

This file is a *template*: :mod:`rattle.core.loops` puts it with ``loop.py`` into the loop
module of this stepper, compiled once for all models and cached on disk; the model's
``rhs(t, y, p, dy, W, ix)`` is an argument, called through ``call_rhs`` (see
``rattle.core.abi``). Do not import it to run it.

Interface shared by every stepper (see ``loop.py``):

``ADAPTIVE``, ``NSTAGE_EVALS`` (rhs calls per step), ``LAST`` (row of ``K`` holding
f(t+h, y_new), reused as the next step's first stage: FSAL),
``stepper_step(rhs, t, y, h, p, W, ix, K, ytmp, ynew)``, ``stepper_error(h, K, i)`` (state
i's error estimate of the step just taken: computed where the error norm needs it, in the
same pass over the states), ``stepper_dense_prep(y, ynew, h, K, D)``,
``stepper_dense(D, s, out)`` with s in [0, 1].
"""
import numpy as np
from numba import njit

ADAPTIVE = True
ORDER = 5
NSTAGE_EVALS = 6
NK = 7
ND = 5
LAST = 6

C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (
    9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
)
A71, A73, A74, A75, A76 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4, E5, E6, E7 = (
    71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
)
D1, D3, D4, D5, D6, D7 = (
    -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0,
)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_step(rhs, t, y, h, p, W, ix, K, ytmp, ynew):
    """One DOPRI5 step from (t, y) with K[0] = f(t, y); fills ynew and K[1..6]."""
    n = y.size
    for i in range(n):
        ytmp[i] = y[i] + h * A21 * K[0, i]
    call_rhs(rhs, t + C2 * h, ytmp, p, K[1], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + h * (A31 * K[0, i] + A32 * K[1, i])
    call_rhs(rhs, t + C3 * h, ytmp, p, K[2], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + h * (A41 * K[0, i] + A42 * K[1, i] + A43 * K[2, i])
    call_rhs(rhs, t + C4 * h, ytmp, p, K[3], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + h * (A51 * K[0, i] + A52 * K[1, i] + A53 * K[2, i] + A54 * K[3, i])
    call_rhs(rhs, t + C5 * h, ytmp, p, K[4], W, ix)
    for i in range(n):
        ytmp[i] = y[i] + h * (
            A61 * K[0, i] + A62 * K[1, i] + A63 * K[2, i] + A64 * K[3, i] + A65 * K[4, i]
        )
    call_rhs(rhs, t + h, ytmp, p, K[5], W, ix)
    for i in range(n):
        ynew[i] = y[i] + h * (
            A71 * K[0, i] + A73 * K[2, i] + A74 * K[3, i] + A75 * K[4, i] + A76 * K[5, i]
        )
    call_rhs(rhs, t + h, ynew, p, K[6], W, ix)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_error(h, K, i):
    """Error estimate of state i over the step just taken: the 5th-order solution less the
    embedded 4th-order one."""
    return h * (E1 * K[0, i] + E3 * K[2, i] + E4 * K[3, i] + E5 * K[4, i] + E6 * K[5, i]
                + E7 * K[6, i])


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_dense_prep(y, ynew, h, K, D):
    """Coefficients of the continuous extension over the step just accepted."""
    n = y.size
    for i in range(n):
        ydiff = ynew[i] - y[i]
        bspl = h * K[0, i] - ydiff
        D[0, i] = y[i]
        D[1, i] = ydiff
        D[2, i] = bspl
        D[3, i] = ydiff - h * K[6, i] - bspl
        D[4, i] = h * (
            D1 * K[0, i] + D3 * K[2, i] + D4 * K[3, i] + D5 * K[4, i] + D6 * K[5, i]
            + D7 * K[6, i]
        )


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def stepper_dense(D, s, out):
    """y(t + s h), s in [0, 1]."""
    s1 = 1.0 - s
    for i in range(out.size):
        out[i] = D[0, i] + s * (D[1, i] + s1 * (D[2, i] + s * (D[3, i] + s1 * D[4, i])))
