"""The two source blocks of the two-inertia benchmark (a plugin file, ``plugins:`` in the
model): a harmonic drive torque and a tanh-regularised Coulomb drag, both to the housing."""
import math

from rattle.core.block import Block, Flange, Output, Param
from rattle.core.jit import jit


@jit
def sine_torque_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = p[0] + p[1] * math.sin(2.0 * math.pi * p[2] * t)
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[a]


@jit
def tanh_drag_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * math.tanh(omega[a] / p[1])
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = -T * omega[a]
    e[2] = 0.0


class SineTorque(Block):
    name = "sine_torque"
    summary = "T = T0 + A sin(2 pi f t) on a flange."
    equation = "T = T0 + A sin(2 pi f t)"
    ports = (Flange("flange", "driven body"),)
    params = (Param("T0", "N*m", "mean torque", default=0.0),
              Param("A", "N*m", "amplitude", default=0.0),
              Param("f", "Hz", "frequency", default=0.0, low=0.0))
    outputs = (Output("torque", "N*m", "torque on the flange"),)
    kernel = sine_torque_kernel


class TanhDrag(Block):
    name = "tanh_drag"
    summary = "Coulomb drag to the housing, regularised: T = -T_c tanh(omega / omega_eps)."
    equation = "T = -T_c tanh(omega / omega_eps)"
    ports = (Flange("flange", "braked body"),)
    params = (Param("T_c", "N*m", "Coulomb drag torque", low=0.0),
              Param("omega_eps", "rad/s", "regularisation speed", default=1.0, low=0.0,
                    low_open=True))
    outputs = (Output("torque", "N*m", "drag torque"),)
    kernel = tanh_drag_kernel
