"""Gear mesh with backlash (seed eq. 4-8) and a selectable contact law."""
import math

import numpy as np
from ..core.jit import jit

from ..core.block import Block, Flange, Output, Param, ParamError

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


# Packed slots of the optional tooth-passing variation, after the 8 base entries. A mesh
# with a variation is computed by a kernel of its own (GearMesh.kernels_for), so the default
# one, the hottest kernel of a driveline, pays nothing for the option.
P_TEETH, P_EPS, P_PHI, P_TE, P_TE_PHASE = 8, 9, 12, 15, 16
N_HARMONICS = 3


@jit
def mesh_modulation(theta_a, p):
    """(g, dg, e, de) at the angle theta_a of gear a, with z_a teeth (mesh angle z_a theta_a):

    g  = k(theta_a) / k_m = 1 + sum_n eps_n cos(n z_a theta_a + phi_n)   (n = 1..3)
    e  = e_0 cos(z_a theta_a + phi_e)     static transmission error (m)
    dg = dg/dtheta_a (1/rad), de = de/dtheta_a (m/rad)
    """
    z = p[P_TEETH]
    g = 1.0
    dg = 0.0
    for i in range(N_HARMONICS):
        nz = (i + 1) * z
        arg = nz * theta_a + p[P_PHI + i]
        g += p[P_EPS + i] * math.cos(arg)
        dg -= p[P_EPS + i] * nz * math.sin(arg)
    arg = z * theta_a + p[P_TE_PHASE]
    te = p[P_TE] * math.cos(arg)
    dte = -p[P_TE] * z * math.sin(arg)
    return g, dg, te, dte


@jit
def mesh_response(a, b, X, Xd, k, omega, p, y, tau, e):
    """The contact law on the spring coordinate X (rate Xd) with stiffness k: adds the
    torques, writes the force and contact outputs and the ledger; returns (F, f)."""
    Ra = p[0]
    Rb = p[1]
    c = p[3]
    half = 0.5 * p[4]
    law = int(p[5])
    one_way = p[6]  # 1.0: the seed's one-way coupling, 0.0: full
    c_gap = p[7]
    F, Fc = mesh_force(X, Xd, half, k, c, law)
    # the oil between the flanks while the gap is open (0 in contact: the law's c acts there)
    F += c_gap * Xd * (1.0 if -half < X < half else 0.0)
    # branch-free on purpose: numba compiles the branchy form of this kernel ~20x slower
    tau[a] -= (1.0 - one_way) * F * Ra
    tau[b] += F * Rb
    f = dead_zone(X, half)
    y[0] = F
    y[2] = 1.0 if f > 0.0 else (-1.0 if f < 0.0 else 0.0)
    # power taken from the bodies is F Xdot; the spring stores 1/2 k f^2 (d/dt = Fc Xdot)
    e[0] = 0.5 * k * f * f
    e[1] = (F - Fc) * Xd
    # one way, the driver feels no reaction: the mesh then supplies F R_a omega_a
    e[2] = one_way * F * Ra * omega[a]
    return F, f


@jit
def modulated_mesh(a, b, X, Xd, theta, omega, p, y, tau, e):
    """The mesh with k(theta_a) and the transmission error e(theta_a): the law acts on
    X - e at the rate Xd - e' omega_a. With the stored energy 1/2 k(theta_a) f^2 and the
    torques of the law (no -dV/dtheta_a on a), the excitation supplies
    omega_a (1/2 k_m g' f^2 - F e'): the work of the parametric and TE excitation."""
    g, dg, te, dte = mesh_modulation(theta[a], p)
    wa = omega[a]
    F, f = mesh_response(a, b, X - te, Xd - dte * wa, p[2] * g, omega, p, y, tau, e)
    e[2] += wa * (0.5 * p[2] * dg * f * f - F * dte)


@jit
def gear_mesh_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """The mesh of constant stiffness k_m (the default)."""
    a = ports[0]
    b = ports[1]
    X = p[0] * theta[a] - p[1] * theta[b]
    Xd = p[0] * omega[a] - p[1] * omega[b]
    y[1] = X
    mesh_response(a, b, X, Xd, p[2], omega, p, y, tau, e)


@jit
def varying_mesh_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """The mesh with the tooth-passing variation (see modulated_mesh). A kernel of its own,
    not a branch of the default one: the branch made the reference rhs 20 % slower."""
    a = ports[0]
    b = ports[1]
    X = p[0] * theta[a] - p[1] * theta[b]
    Xd = p[0] * omega[a] - p[1] * omega[b]
    y[1] = X
    modulated_mesh(a, b, X, Xd, theta, omega, p, y, tau, e)


@jit
def gear_mesh_clearance(theta, omega, ports, p):
    a = ports[0]
    b = ports[1]
    X = p[0] * theta[a] - p[1] * theta[b]
    Xd = p[0] * omega[a] - p[1] * omega[b]
    return X, Xd, 0.5 * p[4]


@jit
def varying_mesh_clearance(theta, omega, ports, p):
    """The flanks touch where the spring coordinate X - e reaches the gap."""
    a = ports[0]
    b = ports[1]
    X = p[0] * theta[a] - p[1] * theta[b]
    Xd = p[0] * omega[a] - p[1] * omega[b]
    _, _, te, dte = mesh_modulation(theta[a], p)
    return X - te, Xd - dte * omega[a], 0.5 * p[4]


def varies(values):
    """Does the mesh have a tooth-passing variation (a stiffness harmonic or a TE)?"""
    eps = values.get("stiffness_harmonics") or ()
    return any(a != 0.0 for a in eps) or values.get("te_amplitude", 0.0) > 0.0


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
        "contacts: drive flank (X = +b/2) or coast flank (X = -b/2); the solver locates\n"
        "    every entry and exit and records their time and Xdot, the flank and the peak\n"
        "    force; an entry is an impact when 1/2 m_eq Xdot^2 >= solver.impact_energy\n"
        "    (default 1e-7 J), m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b) (docs/physics.md 11.1)\n"
        "Tooth-passing variation (optional; off by default: constant k_m, no error):\n"
        "    k(theta_a) = k_m (1 + sum_n eps_n cos(n z_a theta_a + phi_n)),  n = 1..3\n"
        "    e(theta_a) = e_0 cos(z_a theta_a + phi_e)   static transmission error\n"
        "    the law acts on X - e(theta_a) (rate Xdot - e' omega_a) with k(theta_a);\n"
        "    the output X stays R_a theta_a - R_b theta_b; the excitation supplies\n"
        "    omega_a (1/2 dk/dtheta_a f^2 - F de/dtheta_a) to the energy ledger"
    )
    ports = (Flange("a", "driving gear (pinion) body"), Flange("b", "driven gear body"))
    params = (
        Param("base_radius_a", "m", "base-circle radius of gear a", low=0.0, low_open=True,
              typical=(1e-3, 0.5)),
        Param("base_radius_b", "m", "base-circle radius of gear b", low=0.0, low_open=True,
              typical=(1e-3, 0.5)),
        Param("k", "N/m", "mean mesh stiffness k_m", low=0.0, low_open=True, typical=(1e6, 1e11)),
        Param("c", "N*s/m", "mesh damping c_m", default=0.0, low=0.0, typical=(0.01, 1e6)),
        Param("backlash", "m", "total backlash b along the line of action (b/2 each side)",
              default=0.0, low=0.0, typical=(1e-6, 1e-3)),
        Param("law", "1", "contact law", default="no_pull", kind="choice", choices=LAWS),
        Param("coupling", "1", "full: equal and opposite torques; one_way: the seed's "
              "approximation (section 2), gear a is driven kinematically and feels no "
              "reaction", default="full", kind="choice", choices=COUPLINGS),
        Param("gap_damping", "N*s/m", "viscous coupling c_gap of the flanks while the gap "
              "is open (oil squeeze); equal to c with the seed law: damping at all times",
              default=0.0, low=0.0, typical=(1e-3, 1e5)),
        Param("teeth_a", "1", "number of teeth z_a of gear a: the mesh (tooth-passing) "
              "angle is 2 pi / z_a of theta_a; needed by stiffness_harmonics and "
              "te_amplitude", default=None, low=1, kind="int", typical=(3, 500)),
        Param("stiffness_harmonics", "1", "relative amplitudes eps_n of the first n <= 3 "
              "harmonics of the mesh stiffness, k = k_m (1 + sum eps_n cos(n z_a theta_a + "
              "phi_n)); sum |eps_n| < 1 (default: constant k_m)", default=None, kind="list"),
        Param("stiffness_phases", "rad", "phases phi_n of the stiffness harmonics, one per "
              "harmonic (default 0)", default=None, kind="list"),
        Param("te_amplitude", "m", "amplitude e_0 of the static transmission error at the "
              "mesh frequency, e = e_0 cos(z_a theta_a + phi_e) along the line of action",
              default=0.0, low=0.0, typical=(1e-8, 1e-3)),
        Param("te_phase", "rad", "phase phi_e of the static transmission error",
              default=0.0),
    )
    outputs = (
        Output("force", "N", "mesh force F along the line of action"),
        Output("X", "m", "relative displacement X = R_a theta_a - R_b theta_b"),
        Output("contact", "1", "contact state: +1 drive flank, 0 gap, -1 coast flank"),
    )
    kernel = gear_mesh_kernel
    clearance_kernel = gear_mesh_clearance

    @classmethod
    def kernels_for(cls, values):
        if varies(values):
            return varying_mesh_kernel, varying_mesh_clearance
        return gear_mesh_kernel, gear_mesh_clearance

    @classmethod
    def speed_ratio(cls, values):
        return values["base_radius_a"] / values["base_radius_b"]

    @classmethod
    def contact_duration(cls, values, inertia_a, inertia_b):
        """pi sqrt(m_eq / k) with m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b); k is the
        largest mesh stiffness, k_m (1 + sum |eps_n|), with a stiffness variation."""
        eps = values.get("stiffness_harmonics") or ()
        k_max = values["k"] * (1.0 + sum(abs(a) for a in eps))
        return contact_duration(k_max, ((inertia_a, values["base_radius_a"]),
                                              (inertia_b, values["base_radius_b"])))

    @classmethod
    def position_scale(cls, values):
        b = values["backlash"]
        if b <= 0.0:
            return None
        return (b / values["base_radius_a"], b / values["base_radius_b"])

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        eps = list(v.get("stiffness_harmonics") or ())
        phases = v.get("stiffness_phases")
        if len(eps) > N_HARMONICS:
            raise ParamError("stiffness_harmonics", f"at most {N_HARMONICS} harmonics, got "
                             f"{len(eps)}")
        if phases is not None and len(phases) != len(eps):
            raise ParamError("stiffness_phases", f"{len(phases)} phases for {len(eps)} "
                             "stiffness harmonics: give one phase per harmonic")
        if not sum(abs(a) for a in eps) < 1.0:
            # k(theta_a) must stay positive at every mesh angle
            raise ParamError("stiffness_harmonics", "sum of |eps_n| must be < 1 (the mesh "
                             "stiffness would reach zero or below)")
        if varies(v) and v.get("teeth_a") is None:
            field = "stiffness_harmonics" if eps else "te_amplitude"
            raise ParamError(field, "a tooth-passing variation needs teeth_a, the number of "
                             "teeth of gear a")
        return v

    @classmethod
    def pack(cls, values):
        eps = list(values.get("stiffness_harmonics") or ())
        phases = list(values.get("stiffness_phases") or [0.0] * len(eps))
        pad = [0.0] * (N_HARMONICS - len(eps))
        teeth = values.get("teeth_a")
        return np.array(
            [values["base_radius_a"], values["base_radius_b"], values["k"], values["c"],
             values["backlash"], float(LAWS.index(values["law"])),
             float(COUPLINGS.index(values["coupling"])), values["gap_damping"],
             0.0 if teeth is None else float(teeth),
             *eps, *pad, *phases, *pad, values["te_amplitude"], values["te_phase"]],
            dtype=np.float64,
        )
