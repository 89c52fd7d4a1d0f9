"""Open bevel differential with an elastic, backlashed spider mesh and an optional viscous
limited-slip coupling (docs/physics.md, section "Open differential").

The spider gears are massless: their torque balance makes the two side gears take equal
torques at every instant, and their rolling makes the carrier turn at the mean of the side
shafts' speeds. The block is the one spring between the carrier's angle and that mean,

    X = theta_c - (theta_l + theta_r) / 2      (rad, at the carrier)

with the dead zone and contact law of a gear mesh (blocks/mesh.py) on X: the lumped
backlash and stiffness of the bevel meshes referred to the carrier.
"""
import numpy as np

from ..core.block import Block, Flange, Output, Param
from ..core.jit import jit
from .mesh import LAWS, contact_duration, dead_zone, mesh_force

P_K, P_C, P_B, P_LAW, P_CGAP, P_CLSD = range(6)
ARMS = (1.0, 0.5, 0.5)  # |dX/dtheta| at carrier, left, right


@jit
def spider_X(theta, ports):
    return theta[ports[0]] - 0.5 * (theta[ports[1]] + theta[ports[2]])


@jit
def differential_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """T = law(X) on the carrier (-T), T / 2 on each side; the viscous limited slip
    T_v = c_lsd (omega_l - omega_r) brakes the faster side and drives the slower one."""
    c = ports[0]
    l = ports[1]
    r = ports[2]
    X = spider_X(theta, ports)
    Xd = spider_X(omega, ports)
    half = 0.5 * p[P_B]
    k = p[P_K]
    T, Tc = mesh_force(X, Xd, half, k, p[P_C], int(p[P_LAW]))
    T += p[P_CGAP] * Xd * (1.0 if -half < X < half else 0.0)
    slip = omega[l] - omega[r]
    Tv = p[P_CLSD] * slip
    tau[c] -= T
    tau[l] += 0.5 * T - Tv
    tau[r] += 0.5 * T + Tv
    f = dead_zone(X, half)
    y[0] = T
    y[1] = X
    y[2] = 1.0 if f > 0.0 else (-1.0 if f < 0.0 else 0.0)
    y[3] = Tv
    e[0] = 0.5 * k * f * f
    e[1] = (T - Tc) * Xd + Tv * slip
    e[2] = 0.0


@jit
def differential_clearance(theta, omega, ports, p):
    return spider_X(theta, ports), spider_X(omega, ports), 0.5 * p[P_B]


class OpenDifferential(Block):
    name = "open_differential"
    summary = ("Open bevel differential: carrier and two side shafts, equal torques, the "
               "carrier at the mean speed; elastic spider mesh with backlash, optional "
               "viscous limited slip.")
    equation = (
        "X = theta_c - (theta_l + theta_r) / 2   (rad, referred to the carrier)\n"
        "T = law of gear_mesh on X with k, c and the backlash b (dead zone |X| < b/2):\n"
        "    f(X) = X -+ b/2 outside the gap, 0 inside; seed T = k f + c fdot; no_pull:\n"
        "    T = 0 where it would pull; elasto_backlash; + c_gap Xdot in the open gap\n"
        "torques: -T on the carrier, T/2 - T_v on the left side, T/2 + T_v on the right\n"
        "    (massless spiders: the sides take equal torques T/2 at every instant)\n"
        "limited slip (viscous): T_v = c_lsd (omega_l - omega_r); a plate-type unit is a\n"
        "    friction_clutch between the two sides (its capacity is the locking torque)\n"
        "closed and steady: omega_c = (omega_l + omega_r) / 2\n"
        "contacts: as gear_mesh, Xdot in rad/s; m_eq = 1 / (1/J_c + 1/(4 J_l) + 1/(4 J_r))\n"
        "energy: stored 1/2 k f^2, dissipated (T - k f) Xdot + c_lsd (omega_l - omega_r)^2"
    )
    ports = (Flange("carrier", "differential carrier (crown wheel)"),
             Flange("left", "left side gear / half shaft"),
             Flange("right", "right side gear / half shaft"))
    params = (
        Param("k", "N*m/rad", "torsional stiffness of the spider meshes referred to the "
              "carrier angle X", low=0.0, low_open=True, typical=(1e3, 1e8)),
        Param("c", "N*m*s/rad", "damping of the spider meshes at the carrier", default=0.0,
              low=0.0, typical=(1e-3, 1e4)),
        Param("backlash", "rad", "total backlash b of the spider meshes at the carrier "
              "(b/2 each side)", default=0.0, low=0.0, typical=(1e-5, 0.05)),
        Param("law", "1", "contact law (as gear_mesh)", default="no_pull", kind="choice",
              choices=LAWS),
        Param("gap_damping", "N*m*s/rad", "viscous coupling in the open gap (oil)",
              default=0.0, low=0.0, typical=(1e-4, 1e3)),
        Param("c_lsd", "N*m*s/rad", "viscous limited-slip coefficient between the two sides "
              "(0: open)", default=0.0, low=0.0, typical=(0.1, 1e4)),
    )
    outputs = (
        Output("torque", "N*m", "carrier torque T (each side takes T/2)"),
        Output("X", "rad", "spider twist X = theta_c - (theta_l + theta_r) / 2"),
        Output("contact", "1", "contact state: +1 drive flank, 0 gap, -1 coast flank"),
        Output("lsd_torque", "N*m", "viscous limited-slip torque T_v = c_lsd (omega_l - "
               "omega_r)"),
    )
    kernel = differential_kernel
    clearance_kernel = differential_clearance
    clearance_unit = "rad"

    @classmethod
    def pack(cls, values):
        return np.array([values["k"], values["c"], values["backlash"],
                         float(LAWS.index(values["law"])), values["gap_damping"],
                         values["c_lsd"]], dtype=np.float64)

    @classmethod
    def lever_arms(cls, values):
        return ARMS

    @classmethod
    def speed_relation(cls, values):
        """omega_c - (omega_l + omega_r) / 2 = 0 in steady motion."""
        return (1.0, -0.5, -0.5)

    @classmethod
    def contact_duration(cls, values, *inertias):
        return contact_duration(values["k"], tuple(zip(inertias, ARMS)))

    @classmethod
    def position_scale(cls, values):
        b = values["backlash"]
        return None if b <= 0.0 else tuple(b / a for a in ARMS)
