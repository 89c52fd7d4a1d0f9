"""Gearbox oil: viscosity and density from the oil temperature, as signals for the drags.

One ``oil`` block feeds every drag block of a model (``inputs: {nu: oil.nu, rho: oil.rho}``),
so that one temperature changes all of them consistently.
"""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Output, Param, ParamError, Signal

T_40 = 313.15  # K, the reference temperatures of the data sheet viscosities
T_100 = 373.15
CST = 1e-6  # m^2/s per cSt (mm^2/s)


def walther_constants(nu_40, nu_100):
    """(A, B) of ASTM D341 / Walther through the two data sheet points (nu in m^2/s).

    log10(log10(nu_cSt + 0.7)) = A - B log10(T_K), so
    B = (W_40 - W_100) / (log10 T_100 - log10 T_40),  A = W_40 + B log10 T_40.
    """
    w40 = math.log10(math.log10(nu_40 / CST + 0.7))
    w100 = math.log10(math.log10(nu_100 / CST + 0.7))
    B = (w40 - w100) / (math.log10(T_100) - math.log10(T_40))
    A = w40 + B * math.log10(T_40)
    return A, B


@jit
def walther_viscosity(T, A, B):
    """Kinematic viscosity (m^2/s) at T (K): nu_cSt = 10^(10^(A - B log10 T)) - 0.7."""
    return (10.0 ** (10.0 ** (A - B * math.log10(T))) - 0.7) * 1e-6


@jit
def oil_density(T, rho_ref, T_rho_ref, expansion):
    """Density (kg/m^3) with a constant volumetric expansion coefficient (1/K):
    rho = rho_ref / (1 + expansion (T - T_rho_ref)) (mass conserved, volume grows linearly)."""
    return rho_ref / (1.0 + expansion * (T - T_rho_ref))


@jit
def oil_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    T = u[0]
    nu = walther_viscosity(T, p[0], p[1])
    rho = oil_density(T, p[2], p[3], p[4])
    y[0] = nu
    y[1] = rho
    y[2] = rho * nu
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


class Oil(Block):
    name = "oil"
    summary = "Gearbox oil properties (nu, rho, eta) from its temperature, for the drag blocks."
    equation = (
        "ASTM D341 / Walther, fitted through nu_40 (313.15 K) and nu_100 (373.15 K):\n"
        "    log10(log10(nu_cSt + 0.7)) = A - B log10(T),  T in K\n"
        "rho = rho_ref / (1 + expansion (T - T_rho_ref))   (expansion = 0: constant density)\n"
        "eta = rho nu\n"
        "No ports: it only outputs signals. The temperature input is an absolute\n"
        "temperature in kelvin: '80 degC' reads as 353.15 K; a difference such as\n"
        "'80 delta_degC' is refused.\n"
        "The simple Walther form (no low-viscosity correction terms of D341) holds for\n"
        "nu above about 2 cSt; it is an interpolation between the two points and a mild\n"
        "extrapolation outside them (0-150 degC is common practice).\n"
        "nu_40 = nu_100 gives a constant viscosity."
    )
    inputs = (
        Signal("temperature", "K", "oil temperature in kelvin (80 degC = 353.15 K); wire a "
               "thermal model's output or give a constant", default=353.15),
    )
    params = (
        Param("nu_40", "m^2/s", "kinematic viscosity at 40 degC (data sheet; write e.g. "
              "'100 cSt')", low=0.3e-6, low_open=True, typical=(2e-6, 2e-3)),
        Param("nu_100", "m^2/s", "kinematic viscosity at 100 degC (data sheet; e.g. '15 cSt')",
              low=0.3e-6, low_open=True, typical=(5e-7, 2e-4)),
        Param("rho_ref", "kg/m^3", "density at T_rho_ref (data sheets give it at 15 degC)",
              default=870.0, low=0.0, low_open=True, typical=(600.0, 1200.0)),
        Param("T_rho_ref", "K", "temperature of rho_ref, in kelvin (288.15 K = 15 degC)",
              default=288.15, low=0.0, low_open=True, typical=(250.0, 400.0)),
        Param("expansion", "1/K", "volumetric thermal expansion coefficient (about 6.5e-4 for "
              "mineral gear oils; 0 for a constant density)", default=6.5e-4, low=0.0,
              high=0.01, typical=(1e-4, 2e-3)),
    )
    outputs = (
        Output("nu", "m^2/s", "kinematic viscosity"),
        Output("rho", "kg/m^3", "density"),
        Output("eta", "Pa*s", "dynamic viscosity rho nu"),
    )
    kernel = oil_kernel

    @classmethod
    def resolve(cls, values):
        if values["nu_100"] > values["nu_40"]:
            # equal values are allowed: a constant viscosity (B = 0), e.g. for a test rig
            raise ParamError("nu_100", "an oil thins when hot: need nu_100 <= nu_40")
        A, B = walther_constants(values["nu_40"], values["nu_100"])
        return dict(values, _A=A, _B=B)

    @classmethod
    def pack(cls, values):
        return np.array([values["_A"], values["_B"], values["rho_ref"], values["T_rho_ref"],
                         values["expansion"]], dtype=np.float64)
