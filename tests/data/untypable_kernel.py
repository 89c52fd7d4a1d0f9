"""A plugin for the tests whose kernel numba cannot compile (it formats a float as text)."""
from rattle.core.block import Block, Flange, Output, Param
from rattle.core.jit import jit


@jit
def text_brake_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a]
    tau[a] += T
    y[0] = float(str(T))  # numba has no str(float): a typing error
    e[0] = 0.0
    e[1] = -T * omega[a]
    e[2] = 0.0


class TextBrake(Block):
    name = "text_brake"
    summary = "A viscous brake whose kernel does not compile (test plugin)."
    equation = "T = -c omega"
    ports = (Flange("flange", "braked body"),)
    params = (Param("c", "N*m*s/rad", "viscous coefficient", low=0.0),)
    outputs = (Output("torque", "N*m", "brake torque"),)
    kernel = text_brake_kernel
