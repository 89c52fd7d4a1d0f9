"""A third-party block kept outside the package: a viscous brake to the housing.

T = -c omega on its flange. Used by the plugin tests.
"""
import numpy as np
from numba import njit

from rattle.core.block import Block, Flange, Output, Param


@njit(cache=True)
def viscous_brake_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a]
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = p[0] * omega[a] * omega[a]
    e[2] = 0.0


class ViscousBrake(Block):
    name = "viscous_brake"
    summary = "Viscous brake to the housing (test plugin)."
    equation = "T = -c omega"
    ports = (Flange("flange", "braked body"),)
    params = (Param("c", "N*m*s/rad", "viscous coefficient", low=0.0),)
    outputs = (Output("torque", "N*m", "brake torque"),)
    kernel = viscous_brake_kernel
