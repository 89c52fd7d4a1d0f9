"""A plugin spring whose stored energy is reported times a factor: 1 is right, any other
value an energy ledger that does not close (tests/core/test_plausibility.py). Its
parameters declare no typical range: a plugin's values are not checked."""
from rattle.core.block import Block, Flange, Output, Param
from rattle.core.jit import jit


@jit
def ledger_spring_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    twist = theta[a] - theta[b]
    T = p[0] * twist
    tau[a] -= T
    tau[b] += T
    y[0] = T
    e[0] = p[1] * 0.5 * p[0] * twist * twist  # stored energy, times the factor
    e[1] = 0.0
    e[2] = 0.0


class LedgerSpring(Block):
    name = "ledger_spring"
    summary = "Torsional spring that reports its stored energy times a factor (test plugin)."
    equation = "T = k (theta_a - theta_b); stored energy factor * 1/2 k twist^2"
    ports = (Flange("a", "first body"), Flange("b", "second body"))
    params = (Param("k", "N*m/rad", "stiffness", low=0.0),
              Param("factor", "1", "factor on the reported stored energy", default=1.0))
    outputs = (Output("torque", "N*m", "spring torque"),)
    kernel = ledger_spring_kernel
