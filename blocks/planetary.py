"""Planetary gear sets: the elastic planet meshes with backlash, and the ideal (rigid) set
with one member held (docs/physics.md, section "Planetary gear sets").

Torsional (lumped) model of a simple planetary set, as in Lin & Parker's and Kahraman's
torsional models: every member turns about its own axis (sun s, ring r, carrier c, planet p
on its pin on the carrier); each sun-planet and planet-ring mesh is a spring along its line
of action, with the backlash dead zone and the contact law of ``gear_mesh``. With the base
radii R_s, R_r, R_p (one pressure angle, so that R_r = R_s + 2 R_p) the displacement of a
mesh along its line of action is

    sun mesh  (external): X = R_s theta_s + R_p theta_p - (R_s + R_p) theta_c
    ring mesh (internal): X = R_r theta_r - R_p theta_p - (R_r - R_p) theta_c

(the carrier's arm R_s + R_p = R_r - R_p is the planet pin's radius times cos alpha). With
every mesh closed (X = 0) they give Willis' equation

    omega_s + i0 omega_r = (1 + i0) omega_c,   i0 = R_r / R_s = z_r / z_s,
    omega_p - omega_c = -(R_s / R_p) (omega_s - omega_c).
"""
import numpy as np

from ..core.block import Block, Constraint, Flange, Output, Param, ParamError
from ..core.jit import jit
from .mesh import LAWS, dead_zone, mesh_force

MEMBERS = ("sun", "ring")
HELD = ("ring", "sun", "carrier")

# packed parameters of a planet mesh
P_RG, P_RP, P_K, P_C, P_B, P_LAW, P_SIGN, P_ARM, P_CGAP = range(9)


@jit
def planet_mesh_X(theta, ports, p):
    """X = R_g theta_g + s R_p theta_p - a theta_c (s = +1 sun, -1 ring; a = R_g + s R_p)."""
    g = ports[0]
    pl = ports[1]
    c = ports[2]
    return p[P_RG] * theta[g] + p[P_SIGN] * p[P_RP] * theta[pl] - p[P_ARM] * theta[c]


@jit
def planet_mesh_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """The law of gear_mesh on X (mesh.mesh_force) plus the oil in the open gap; torques
    -F R_g on the sun or ring, -s F R_p on the planet, +F a on the carrier: -dX/dtheta_i
    times F, so that the bodies give up F Xdot."""
    g = ports[0]
    pl = ports[1]
    c = ports[2]
    X = planet_mesh_X(theta, ports, p)
    Xd = planet_mesh_X(omega, ports, p)
    half = 0.5 * p[P_B]
    k = p[P_K]
    F, Fc = mesh_force(X, Xd, half, k, p[P_C], int(p[P_LAW]))
    F += p[P_CGAP] * Xd * (1.0 if -half < X < half else 0.0)
    tau[g] -= F * p[P_RG]
    tau[pl] -= p[P_SIGN] * F * p[P_RP]
    tau[c] += F * p[P_ARM]
    f = dead_zone(X, half)
    y[0] = F
    y[1] = X
    y[2] = 1.0 if f > 0.0 else (-1.0 if f < 0.0 else 0.0)
    e[0] = 0.5 * k * f * f
    e[1] = (F - Fc) * Xd
    e[2] = 0.0


@jit
def planet_mesh_clearance(theta, omega, ports, p):
    return planet_mesh_X(theta, ports, p), planet_mesh_X(omega, ports, p), 0.5 * p[P_B]


def lever_arms(values):
    """|dX/dtheta| at the ports (gear, planet, carrier): R_g, R_p, a."""
    Rg, Rp = values["base_radius_gear"], values["base_radius_planet"]
    s = 1.0 if values["member"] == "sun" else -1.0
    return (Rg, Rp, Rg + s * Rp)


class PlanetMesh(Block):
    name = "planet_mesh"
    summary = ("One mesh of a planetary set: sun-planet or planet-ring, with backlash, "
               "stiffness and contact records as a gear_mesh, the carrier as third port.")
    equation = (
        "sun mesh  (member sun, external):  X = R_s theta_s + R_p theta_p - (R_s + R_p) theta_c\n"
        "ring mesh (member ring, internal): X = R_r theta_r - R_p theta_p - (R_r - R_p) theta_c\n"
        "    (R the base radii; the carrier's arm a = R_s + R_p = R_r - R_p)\n"
        "F: the law of gear_mesh on X: f(X) = X -+ b/2 outside the gap, 0 inside;\n"
        "    seed F = k f + c fdot; no_pull: F = 0 where it would pull; elasto_backlash;\n"
        "    + c_gap Xdot while the gap is open\n"
        "torques: -F R_g on the sun or ring, -s F R_p on the planet (s = +1 sun mesh,\n"
        "    -1 ring mesh), +F a on the carrier (F > 0 when the sun drives the planet,\n"
        "    or the planet drives the ring against a held ring, on the drive flank)\n"
        "both meshes of every planet closed: Willis omega_s + i0 omega_r = (1 + i0) omega_c,\n"
        "    i0 = R_r / R_s; steady torques T_s : T_r : T_c = 1 : i0 : -(1 + i0)\n"
        "contacts as gear_mesh: drive flank X = +b/2, coast flank X = -b/2, every entry and\n"
        "    exit located and recorded; m_eq = 1 / (R_g^2 / J_g + R_p^2 / J_p + a^2 / J_c)\n"
        "energy: stored 1/2 k f^2, dissipated (F - k f) Xdot"
    )
    ports = (Flange("gear", "the sun (member sun) or the ring (member ring)"),
             Flange("planet", "the planet (its spin about its own pin)"),
             Flange("carrier", "the carrier (planet pins)"))
    params = (
        Param("member", "1", "which central gear meshes with the planet: sun (external "
              "mesh) or ring (internal mesh)", default="sun", kind="choice", choices=MEMBERS),
        Param("base_radius_gear", "m", "base-circle radius R_g of the sun or the ring",
              low=0.0, low_open=True, typical=(1e-3, 0.5)),
        Param("base_radius_planet", "m", "base-circle radius R_p of the planet", low=0.0,
              low_open=True, typical=(1e-3, 0.5)),
        Param("k", "N/m", "mesh stiffness", low=0.0, low_open=True, typical=(1e6, 1e11)),
        Param("c", "N*s/m", "mesh damping", default=0.0, low=0.0, typical=(0.01, 1e6)),
        Param("backlash", "m", "total backlash b along the line of action (b/2 each side)",
              default=0.0, low=0.0, typical=(1e-6, 1e-3)),
        Param("law", "1", "contact law (as gear_mesh)", default="no_pull", kind="choice",
              choices=LAWS),
        Param("gap_damping", "N*s/m", "viscous coupling c_gap of the flanks while the gap "
              "is open (oil squeeze)", default=0.0, low=0.0, typical=(1e-3, 1e5)),
    )
    outputs = (
        Output("force", "N", "mesh force F along the line of action"),
        Output("X", "m", "displacement along the line of action (see the equation)"),
        Output("contact", "1", "contact state: +1 drive flank, 0 gap, -1 coast flank"),
    )
    kernel = planet_mesh_kernel
    clearance_kernel = planet_mesh_clearance

    @classmethod
    def resolve(cls, values):
        if values["member"] == "ring" and not values["base_radius_gear"] > values[
                "base_radius_planet"]:
            raise ParamError("base_radius_gear", "a ring must be larger than its planet "
                             "(base_radius_gear > base_radius_planet)")
        return values

    @classmethod
    def pack(cls, values):
        Rg, Rp, arm = lever_arms(values)
        s = 1.0 if values["member"] == "sun" else -1.0
        return np.array([Rg, Rp, values["k"], values["c"], values["backlash"],
                         float(LAWS.index(values["law"])), s, arm, values["gap_damping"]],
                        dtype=np.float64)

    @classmethod
    def lever_arms(cls, values):
        return lever_arms(values)

    @classmethod
    def speed_relation(cls, values):
        """Rolling in steady motion, Xdot = 0: (R_g, s R_p, -a) . (omega_g, omega_p,
        omega_c) = 0 (core/system.py spreads the initial.steady speeds with it)."""
        Rg, Rp, arm = lever_arms(values)
        s = 1.0 if values["member"] == "sun" else -1.0
        return (Rg, s * Rp, -arm)

    @classmethod
    def contact_duration(cls, values, *inertias):
        """pi sqrt(m_eq / k), m_eq = 1 / sum(arm^2 / J) over the three ports."""
        from .mesh import contact_duration

        return contact_duration(values["k"], tuple(zip(inertias, lever_arms(values))))

    @classmethod
    def position_scale(cls, values):
        b = values["backlash"]
        if b <= 0.0:
            return None
        return tuple(b / a for a in lever_arms(values))


def willis_ratio(i0, held):
    """omega_b / omega_a of the ideal set with one member held (see IdealPlanetary)."""
    if held == "ring":  # a = sun, b = carrier
        return 1.0 / (1.0 + i0)
    if held == "sun":  # a = ring, b = carrier
        return i0 / (1.0 + i0)
    return -1.0 / i0  # held carrier: a = sun, b = ring


class IdealPlanetary(Constraint):
    name = "ideal_planetary"
    summary = ("Ideal (rigid, lossless) planetary set with one member held: Willis' "
               "equation between the other two, merged like gear_ratio.")
    equation = (
        "Willis: omega_s + i0 omega_r = (1 + i0) omega_c,  i0 = z_r / z_s > 1\n"
        "held ring:    a = sun,  b = carrier,  omega_b = omega_a / (1 + i0)\n"
        "held sun:     a = ring, b = carrier,  omega_b = i0 omega_a / (1 + i0)\n"
        "held carrier: a = sun,  b = ring,     omega_b = -omega_a / i0\n"
        "torque on a = -(torque on b) omega_b / omega_a; the held member's reaction\n"
        "    (T_s : T_r : T_c = 1 : i0 : -(1 + i0)) goes to the housing, which is not a port\n"
        "(both a and b free and the third member free too: two degrees of freedom with a\n"
        "    coupled mass matrix, which the merger of bodies does not make; use planet_mesh)"
    )
    ports = (Flange("a", "input member (sun, or ring with the sun held)"),
             Flange("b", "output member (carrier, or ring with the carrier held)"))
    params = (
        Param("i0", "1", "stationary ratio z_r / z_s of ring to sun teeth", low=1.0,
              low_open=True, typical=(1.2, 12.0)),
        Param("held", "1", "the member held by the housing", default="ring", kind="choice",
              choices=HELD),
    )

    @classmethod
    def ratio(cls, values):
        return willis_ratio(values["i0"], values["held"])

