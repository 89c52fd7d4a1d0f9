"""Torsional spring-damper, with the stiffness given or computed from shaft sections."""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError


@jit
def spring_damper_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    k = p[0]
    c = p[1]
    twist = theta[a] - theta[b]
    rate = omega[a] - omega[b]
    torque = k * twist + c * rate
    tau[a] -= torque
    tau[b] += torque
    y[0] = torque
    y[1] = twist
    e[0] = 0.5 * k * twist * twist
    e[1] = c * rate * rate
    e[2] = 0.0


def shaft_stiffness(sections, E, poisson):
    """Torsional stiffness of shaft sections in series (seed eq. 18-19, E in Pa).

    k_i = G I_p,i / l_i with G = E / (2 (1 + mu)), I_p = pi (D^4 - d^4) / 32;
    1/k = sum 1/k_i.
    """
    G = E / (2.0 * (1.0 + poisson))
    flex = 0.0
    for D, d, l in sections:
        Ip = math.pi * (D**4 - d**4) / 32.0
        flex += l / (G * Ip)
    return 1.0 / flex


class SpringDamper(Block):
    name = "spring_damper"
    summary = "Torsional spring and viscous damper in parallel (elastic shaft, half shaft)."
    equation = (
        "twist = theta_a - theta_b\n"
        "T = k * twist + c * (omega_a - omega_b);  torque -T on a, +T on b\n"
        "k = 0: a pure damper (the drag of an open wet clutch); it ties no speeds in\n"
        "    initial.steady: its ends start at the speeds the rest of the model gives them\n"
        "k from shaft sections (seed eq. 18-19): k_i = G pi (D^4 - d^4) / (32 l),\n"
        "    G = E / (2 (1 + poisson)),  1/k = sum 1/k_i"
    )
    ports = (Flange("a", "driving side"), Flange("b", "driven side"))
    params = (
        Param("k", "N*m/rad", "torsional stiffness (or give sections); 0 gives a pure "
              "damper", default=None, low=0.0, typical=(1.0, 1e8)),
        Param("c", "N*m*s/rad", "viscous damping coefficient", default=0.0, low=0.0,
              typical=(1e-4, 1e4)),
        Param("sections", "m", "shaft sections in series, each [D, d, l]: outer and inner "
              "diameter and length (used when k is not given)", default=None, kind="table"),
        Param("E", "Pa", "Young's modulus of the shaft material", default=210e9, low=0.0,
              low_open=True, typical=(1e8, 1e12)),
        Param("poisson", "1", "Poisson's ratio of the shaft material", default=0.3, low=0.0,
              high=0.5, high_open=True, typical=(0.05, 0.5)),
    )
    outputs = (
        Output("torque", "N*m", "transmitted torque T (positive when a drives b)"),
        Output("twist", "rad", "twist theta_a - theta_b"),
    )
    kernel = spring_damper_kernel

    @classmethod
    def resolve(cls, values):
        from ..core.units import to_si

        secs = values.get("sections")
        if values.get("k") is None:
            if secs is None:
                raise ParamError("k", "give either k or sections")
            rows = []
            if not isinstance(secs, (list, tuple)) or not secs:
                raise ParamError("sections", "expected a list of [D, d, l] sections")
            for i, row in enumerate(secs):
                if not isinstance(row, (list, tuple)) or len(row) != 3:
                    raise ParamError(f"sections[{i}]", "expected [D, d, l]")
                try:
                    D, d, l = (to_si(v, "m") for v in row)
                except ValueError as exc:
                    raise ParamError(f"sections[{i}]", str(exc)) from None
                if not (D > 0 and 0 <= d < D and l > 0):
                    raise ParamError(f"sections[{i}]", "need D > 0, 0 <= d < D and l > 0")
                rows.append((D, d, l))
            values = dict(values, k=shaft_stiffness(rows, values["E"], values["poisson"]))
        elif secs is not None:
            raise ParamError("sections", "give either k or sections, not both")
        return values

    @classmethod
    def pack(cls, values):
        return np.array([values["k"], values["c"]], dtype=np.float64)

    @classmethod
    def speed_ratio(cls, values):
        # a spring holds its ends at one speed in steady motion; a pure damper (k = 0: the
        # drag of an open wet clutch) slips steadily at any speed difference, so it ties none
        return 1.0 if values["k"] != 0.0 else None
