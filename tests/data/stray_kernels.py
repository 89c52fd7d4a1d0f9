"""Test plugins whose kernels write or read outside the entries they are handed (each a
viscous brake T = -c omega with one fault); rattle must refuse each before it runs."""
from rattle.blocks.backlash import Backlash
from rattle.core.block import Block, Flange, Output, Param, Signal, State
from rattle.core.jit import jit


@jit
def y_past_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a]
    tau[a] += T
    y[0] = T
    y[1] = 2.0 * T  # one output more than declared: another block's output
    e[0] = 0.0
    e[1] = p[0] * omega[a] * omega[a]
    e[2] = 0.0


@jit
def e_past_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a]
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = p[0] * omega[a] * omega[a]
    e[2] = 0.0
    e[3] = 0.5  # past the three energy entries: the next block's stored energy


@jit
def dx_past_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a] - x[0]
    tau[a] += T
    dx[0] = -x[0]
    dx[1] = 1.0  # the block has one state
    y[0] = T
    e[0] = 0.0
    e[1] = -T * omega[a]
    e[2] = 0.0


@jit
def tau_other_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a]
    tau[a] += T
    tau[a + 1] -= T  # a reaction on the next body, which is no port of the block
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


@jit
def u_past_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * omega[a] * u[0] * u[1]  # reads a second input it does not have
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = -T * omega[a]
    e[2] = 0.0


@jit
def omega_other_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    T = -p[0] * (omega[a] - omega[a + 1])  # the speed of a body that is no port of it
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


@jit
def p_writing_clearance(theta, omega, ports, p):
    p[2] *= 0.5  # a clearance function only reads: this halves the backlash at every call
    return theta[ports[0]] - theta[ports[1]], omega[ports[0]] - omega[ports[1]], 0.5 * p[2]


class _Brake(Block):
    summary = "Viscous brake with a fault (test plugin)."
    equation = "T = -c omega"
    ports = (Flange("flange", "braked body"),)
    params = (Param("c", "N*m*s/rad", "viscous coefficient", low=0.0),)
    outputs = (Output("torque", "N*m", "brake torque"),)


class YPast(_Brake):
    name = "y_past_brake"
    kernel = y_past_kernel


class EPast(_Brake):
    name = "e_past_brake"
    kernel = e_past_kernel


class DxPast(_Brake):
    name = "dx_past_brake"
    states = (State("z", "N*m", "a lag state"),)
    kernel = dx_past_kernel


class TauOther(_Brake):
    name = "tau_other_brake"
    kernel = tau_other_kernel


class UPast(_Brake):
    name = "u_past_brake"
    inputs = (Signal("g", "1", "gain", default=1.0),)
    kernel = u_past_kernel


class OmegaOther(_Brake):
    name = "omega_other_brake"
    kernel = omega_other_kernel


class PWritingBacklash(Backlash):
    name = "p_writing_backlash"
    clearance_kernel = p_writing_clearance


BLOCKS = [YPast, EPast, DxPast, TauOther, UPast, OmegaOther, PWritingBacklash]
