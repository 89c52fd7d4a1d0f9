"""A test plugin with two signal inputs: T = a + 10 b on its flange (grouped-call tests),
and a kernel that raises after 5 ms (exception reporting)."""
from numba import njit

from rattle.core.block import Block, Flange, Output, Param, Signal
from rattle.core.jit import jit


@jit
def two_input_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    T = u[0] + 10.0 * u[1]
    tau[ports[0]] += T
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[ports[0]]


@njit(cache=True)  # plain njit: the Python error model, it may raise
def raising_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    if t > 0.005:
        raise ValueError("boom")
    y[0] = 0.0
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


class TwoInputTorque(Block):
    name = "two_input_torque"
    summary = "T = a + 10 b (test plugin)."
    equation = "T = a + 10 b"
    ports = (Flange("flange", "driven body"),)
    inputs = (Signal("a", "N*m", "first input", default=0.0),
              Signal("b", "N*m", "second input", default=0.0))
    outputs = (Output("torque", "N*m", "torque"),)
    kernel = two_input_kernel


class Raising(Block):
    name = "raising_block"
    summary = "Raises after 5 ms (test plugin)."
    ports = (Flange("flange", "body"),)
    params = (Param("c", "1", "unused", default=0.0),)
    outputs = (Output("value", "1", "zero"),)
    kernel = raising_kernel
