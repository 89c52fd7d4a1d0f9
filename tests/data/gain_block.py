"""Test plugin: a signal gain y = k u that also applies y as a torque (feedthrough)."""
from numba import njit

from rattle.core.block import Block, Flange, Output, Param, Signal


@njit(cache=True)
def gain_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    y[0] = p[0] * u[0]
    if ports.size > 0:
        tau[ports[0]] += y[0]
        e[2] = y[0] * omega[ports[0]]
    else:
        e[2] = 0.0
    e[0] = 0.0
    e[1] = 0.0


class Gain(Block):
    name = "gain"
    summary = "y = k u (test plugin)"
    inputs = (Signal("u", "N*m", "input"),)
    outputs = (Output("y", "N*m", "output"),)
    params = (Param("k", "1", "gain"),)
    kernel = gain_kernel


class GainTorque(Gain):
    name = "gain_torque"
    summary = "y = k u, applied as a torque on the flange (test plugin)"
    ports = (Flange("flange", "body"),)
