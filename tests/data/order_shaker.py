"""A third-party excitation kept outside the package: a shaker whose torque is a sum of
orders of its body's angle, with amplitudes that grow as the square of the body's speed
(as an engine's inertia torque does):

    T = sum_k A_k (omega / omega_ref)^2 cos(o_k theta + phase_k)

It declares its orders through the block API (core/block.py: excitation_orders,
order_amplitudes, orders_off), so ``rattle response`` takes it as an excitation. Used by
tests/post/test_response_exciters.py.
"""
import math

import numpy as np
from numba import njit

from rattle.core.block import Block, Flange, Output, Param, ParamError


@njit(cache=True)
def order_shaker_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    n = int(p[1])
    s = (omega[a] / p[0]) ** 2
    T = 0.0
    for k in range(n):
        T += p[2 + n + k] * s * math.cos(p[2 + k] * theta[a] + p[2 + 2 * n + k])
    tau[a] += T
    y[0] = T
    e[0] = 0.0
    e[1] = 0.0
    e[2] = T * omega[a]


class OrderShaker(Block):
    name = "order_shaker"
    summary = "Orders of the body's angle, amplitudes growing with speed squared (test plugin)."
    equation = "T = sum_k A_k (omega / omega_ref)^2 cos(o_k theta + phase_k)"
    ports = (Flange("flange", "shaken body"),)
    params = (
        Param("orders", "1", "orders o_k per revolution", kind="list"),
        Param("amplitudes", "N*m", "amplitudes A_k at omega_ref", kind="list"),
        Param("phases", "rad", "phases phase_k", kind="list"),
        Param("omega_ref", "rad/s", "speed of the given amplitudes", low=0.0, low_open=True),
    )
    outputs = (Output("torque", "N*m", "applied torque"),)
    kernel = order_shaker_kernel

    @classmethod
    def resolve(cls, values):
        n = len(values["orders"])
        if len(values["amplitudes"]) != n or len(values["phases"]) != n:
            raise ParamError("amplitudes", "one amplitude and one phase per order")
        return values

    @classmethod
    def pack(cls, values):
        return np.array([values["omega_ref"], float(len(values["orders"]))]
                        + list(values["orders"]) + list(values["amplitudes"])
                        + list(values["phases"]), dtype=np.float64)

    # --- the order law: rattle response takes this block as an excitation ------------
    @classmethod
    def excitation_orders(cls, values):
        return list(values["orders"])

    @classmethod
    def order_amplitudes(cls, values, omega, inputs):
        scale = (omega / values["omega_ref"]) ** 2
        return scale * np.array(values["amplitudes"]) * np.exp(1j * np.array(values["phases"]))

    @classmethod
    def orders_off(cls, values):
        return {"amplitudes": "[" + ", ".join("0" for _ in values["orders"]) + "]"}
