"""Rotational backlash between two bodies in angle terms: the Modelica Standard Library's
``Modelica.Mechanics.Rotational.Components.ElastoBacklash`` (docs/physics.md section 12).

The contact law is the gear mesh's (:func:`rattle.blocks.mesh.mesh_force`) with the angle
for the displacement, the torsional stiffness and damping for k and c, and no radii. The
signs follow rattle's couplings (spring_damper, clutch_damper): the transmitted torque T is
positive when a drives b, and the clearance coordinate X = theta_a - theta_b is at +b/2 on
that (drive) flank. Modelica writes phi_rel = theta_b - theta_a = -X and tau = -T.
"""

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param
from .mesh import LAWS, contact_duration, dead_zone, mesh_force


@jit
def backlash_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    c = p[0]
    d = p[1]
    half = 0.5 * p[2]
    law = int(p[3])
    X = theta[a] - theta[b]
    Xd = omega[a] - omega[b]
    T, Tc = mesh_force(X, Xd, half, c, d, law)
    tau[a] -= T
    tau[b] += T
    f = dead_zone(X, half)
    y[0] = T
    y[1] = -X
    y[2] = 1.0 if f > 0.0 else (-1.0 if f < 0.0 else 0.0)
    # power taken from the bodies T Xdot; the spring stores 1/2 c f^2 (d/dt = Tc Xdot)
    e[0] = 0.5 * c * f * f
    e[1] = (T - Tc) * Xd
    e[2] = 0.0


@jit
def backlash_clearance(theta, omega, ports, p):
    a = ports[0]
    b = ports[1]
    return theta[a] - theta[b], omega[a] - omega[b], 0.5 * p[2]


class Backlash(Block):
    name = "backlash"
    clearance_unit = "rad"  # X is the twist angle across the gap
    summary = "Rotational backlash with an elastic, damped contact (Modelica ElastoBacklash)."
    equation = (
        "Modelica's variables: phi_rel = theta_b - theta_a, w_rel = omega_b - omega_a\n"
        "gap |phi_rel| < b/2:  tau = 0\n"
        "phi_rel >= b/2:   tau_c = c (phi_rel - b/2), tau_d = d w_rel,\n"
        "                  tau = 0 if tau_c + tau_d <= 0, else tau_c + min(tau_c, tau_d)\n"
        "phi_rel <= -b/2:  tau_c = c (phi_rel + b/2), tau_d = d w_rel,\n"
        "                  tau = 0 if tau_c + tau_d >= 0, else tau_c + max(tau_c, tau_d)\n"
        "    (law elasto_backlash: the damping never outweighs the spring, so the contact\n"
        "    never pulls and the torque is continuous at the entry; law no_pull: tau_c +\n"
        "    tau_d, 0 where its sign disagrees with tau_c; law seed: tau_c + tau_d)\n"
        "torque +tau on a, -tau on b; output torque T = -tau (> 0 when a drives b)\n"
        "clearance X = theta_a - theta_b = -phi_rel: X = +b/2 is the drive flank (a drives\n"
        "    b), X = -b/2 the coast flank; the solver locates every entry and exit and\n"
        "    records their time and Xdot = omega_a - omega_b (rad/s), the flank and the peak\n"
        "    torque |T|; an entry is an impact when 1/2 J_eq Xdot^2 >= solver.impact_energy\n"
        "    (default 1e-7 J; docs/physics.md 11.1)\n"
        "contact duration (undamped) pi sqrt(J_eq / c), J_eq = 1 / (1/J_a + 1/J_b)\n"
        "energy: stored 1/2 c (|phi_rel| - b/2)^2 in contact, dissipated (tau - tau_c) w_rel"
    )
    ports = (Flange("a", "first body (driving side)"), Flange("b", "second body (driven side)"))
    params = (
        Param("c", "N*m/rad", "contact stiffness", low=0.0, low_open=True, typical=(10.0, 1e9)),
        Param("d", "N*m*s/rad", "contact damping", default=0.0, low=0.0, typical=(1e-4, 1e5)),
        Param("b", "rad", "total backlash angle (b/2 on each side of the centre)",
              default=0.0, low=0.0, typical=(1e-6, 0.5)),
        Param("law", "1", "contact law (as gear_mesh): elasto_backlash is Modelica's",
              default="elasto_backlash", kind="choice", choices=LAWS),
    )
    outputs = (
        Output("torque", "N*m", "transmitted torque T = -tau (positive when a drives b)"),
        Output("phi_rel", "rad", "relative angle phi_rel = theta_b - theta_a (Modelica's)"),
        Output("contact", "1", "contact state: +1 drive flank (a drives b, phi_rel <= -b/2), "
               "0 gap, -1 coast flank (phi_rel >= b/2)"),
    )
    kernel = backlash_kernel
    clearance_kernel = backlash_clearance

    @classmethod
    def speed_ratio(cls, values):
        return 1.0

    @classmethod
    def contact_duration(cls, values, inertia_a, inertia_b):
        """pi sqrt(J_eq / c) with J_eq = 1 / (1/J_a + 1/J_b) (a fixed body: 1/J = 0)."""
        return contact_duration(values["c"], ((inertia_a, 1.0), (inertia_b, 1.0)))

    @classmethod
    def position_scale(cls, values):
        b = values["b"]
        if b <= 0.0:
            return None
        return (b, b)

    @classmethod
    def pack(cls, values):
        return np.array([values["c"], values["d"], values["b"],
                         float(LAWS.index(values["law"]))], dtype=np.float64)
