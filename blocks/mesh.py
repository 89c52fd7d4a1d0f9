"""Gear mesh with backlash (seed eq. 4-8) and a selectable contact law."""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param

LAWS = ("seed", "no_pull", "elasto_backlash")
COUPLINGS = ("full", "one_way")
SEED, NO_PULL, ELASTO_BACKLASH = 0, 1, 2


@jit
def dead_zone(X, half):
    """f(X) of seed eq. 7: X - b/2 above the gap, X + b/2 below it, 0 inside."""
    if X >= half:
        return X - half
    if X <= -half:
        return X + half
    return 0.0


@jit
def mesh_force(X, Xd, half, k, c, law):
    """Mesh force F along the line of action and its spring part, for one contact law.

    seed:            F = k f(X) + c fdot(X)  (fdot = Xdot in contact, 0 in the gap; may pull)
    no_pull:         the seed force, set to 0 where its sign disagrees with f(X)
    elasto_backlash: Modelica MSL ElastoBacklash: with F_c = k f, F_d = c Xdot,
                     F = 0 if F_c + F_d has the wrong sign, else F_c + min(F_c, F_d)
                     (drive flank; mirrored on the coast flank), so |F_d| <= |F_c|.
    """
    f = dead_zone(X, half)
    if f == 0.0:
        return 0.0, 0.0
    Fc = k * f
    Fd = c * Xd
    if law == SEED:
        return Fc + Fd, Fc
    if law == NO_PULL:
        F = Fc + Fd
        if F * f < 0.0:
            return 0.0, Fc
        return F, Fc
    # elasto_backlash
    if f > 0.0:
        if Fc + Fd <= 0.0:
            return 0.0, Fc
        return Fc + min(Fc, Fd), Fc
    if Fc + Fd >= 0.0:
        return 0.0, Fc
    return Fc + max(Fc, Fd), Fc


def contact_duration(k, bodies):
    """pi sqrt(m_eq / k), m_eq = 1 / sum(R^2 / J) over ``bodies`` = ((J, R), ...): half a
    period of the contact spring between the bodies (a fixed or unknown body adds 0);
    None if no body can move."""
    inv = sum(R * R / J for J, R in bodies if J is not None and J > 0 and math.isfinite(J))
    return math.pi * math.sqrt(1.0 / inv / k) if inv > 0.0 else None


@jit
def gear_mesh_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    Ra = p[0]
    Rb = p[1]
    k = p[2]
    c = p[3]
    half = 0.5 * p[4]
    law = int(p[5])
    one_way = p[6]  # 1.0: the seed's one-way coupling, 0.0: full
    c_gap = p[7]
    X = Ra * theta[a] - Rb * theta[b]
    Xd = Ra * omega[a] - Rb * omega[b]
    F, Fc = mesh_force(X, Xd, half, k, c, law)
    # the oil between the flanks while the gap is open (0 in contact: the law's c acts there)
    F += c_gap * Xd * (1.0 if -half < X < half else 0.0)
    # branch-free on purpose: numba compiles the branchy form of this kernel ~20x slower
    tau[a] -= (1.0 - one_way) * F * Ra
    tau[b] += F * Rb
    f = dead_zone(X, half)
    y[0] = F
    y[1] = X
    y[2] = 1.0 if f > 0.0 else (-1.0 if f < 0.0 else 0.0)
    # power taken from the bodies is F Xdot; the spring stores 1/2 k f^2 (d/dt = Fc Xdot)
    e[0] = 0.5 * k * f * f
    e[1] = (F - Fc) * Xd
    # one way, the driver feels no reaction: the mesh then supplies F R_a omega_a
    e[2] = one_way * F * Ra * omega[a]


@jit
def gear_mesh_clearance(theta, omega, ports, p):
    a = ports[0]
    b = ports[1]
    X = p[0] * theta[a] - p[1] * theta[b]
    Xd = p[0] * omega[a] - p[1] * omega[b]
    return X, Xd, 0.5 * p[4]


class GearMesh(Block):
    name = "gear_mesh"
    summary = "Gear pair with backlash along the line of action (seed eq. 4-8)."
    equation = (
        "X = R_a theta_a - R_b theta_b                     (seed eq. 4)\n"
        "f(X) = X - b/2 (X >= b/2);  0 (|X| < b/2);  X + b/2 (X <= -b/2)   (eq. 7)\n"
        "seed law:  F = k f(X) + c fdot(X), fdot = Xdot in contact, 0 in the gap (eq. 6, 8)\n"
        "no_pull:   F as seed, but 0 where its sign disagrees with f(X) (flanks only push)\n"
        "elasto_backlash: Modelica ElastoBacklash, damping force limited by the spring force\n"
        "gap damping: F = c_gap Xdot while the gap is open (|X| < b/2), the oil squeezed\n"
        "    between the flanks; c_gap = c with the seed law damps at all times (Kahraman\n"
        "    & Singh's form); c_gap = 0 (default) damps only in contact (the seed's)\n"
        "torque -F R_a on a, +F R_b on b  (F > 0 when a drives b on the drive flank);\n"
        "    coupling one_way drops the torque on a (the seed's section 2 approximation)\n"
        "An impact is the entry from the gap into contact: drive flank (X = +b/2) or coast\n"
        "flank (X = -b/2); the solver locates it and records time, flank and Xdot."
    )
    ports = (Flange("a", "driving gear (pinion) body"), Flange("b", "driven gear body"))
    params = (
        Param("base_radius_a", "m", "base-circle radius of gear a", low=0.0, low_open=True),
        Param("base_radius_b", "m", "base-circle radius of gear b", low=0.0, low_open=True),
        Param("k", "N/m", "mean mesh stiffness k_m", low=0.0, low_open=True),
        Param("c", "N*s/m", "mesh damping c_m", default=0.0, low=0.0),
        Param("backlash", "m", "total backlash b along the line of action (b/2 each side)",
              default=0.0, low=0.0),
        Param("law", "1", "contact law", default="no_pull", kind="choice", choices=LAWS),
        Param("coupling", "1", "full: equal and opposite torques; one_way: the seed's "
              "approximation (section 2), gear a is driven kinematically and feels no "
              "reaction", default="full", kind="choice", choices=COUPLINGS),
        Param("gap_damping", "N*s/m", "viscous coupling c_gap of the flanks while the gap "
              "is open (oil squeeze); equal to c with the seed law: damping at all times",
              default=0.0, low=0.0),
    )
    outputs = (
        Output("force", "N", "mesh force F along the line of action"),
        Output("X", "m", "relative displacement X = R_a theta_a - R_b theta_b"),
        Output("contact", "1", "contact state: +1 drive flank, 0 gap, -1 coast flank"),
    )
    kernel = gear_mesh_kernel
    clearance_kernel = gear_mesh_clearance

    @classmethod
    def speed_ratio(cls, values):
        return values["base_radius_a"] / values["base_radius_b"]

    @classmethod
    def contact_duration(cls, values, inertia_a, inertia_b):
        """pi sqrt(m_eq / k) with m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b)."""
        return contact_duration(values["k"], ((inertia_a, values["base_radius_a"]),
                                              (inertia_b, values["base_radius_b"])))

    @classmethod
    def position_scale(cls, values):
        b = values["backlash"]
        if b <= 0.0:
            return None
        return (b / values["base_radius_a"], b / values["base_radius_b"])

    @classmethod
    def pack(cls, values):
        return np.array(
            [values["base_radius_a"], values["base_radius_b"], values["k"], values["c"],
             values["backlash"], float(LAWS.index(values["law"])),
             float(COUPLINGS.index(values["coupling"])), values["gap_damping"]],
            dtype=np.float64,
        )
