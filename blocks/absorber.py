"""Centrifugal pendulum absorber: point pendulums on circular paths, hinged on a rotating
carrier (a flywheel, a DMF secondary), tuned to an engine order (docs/physics.md section 17).

Each pendulum k is a point mass m whose path is a circle of radius l about a point at
radius R from the carrier's axis (a simple pendulum of length l hinged at R, or a bifilar
pendulum whose centre of mass runs on that circle: it translates, so its own rotational
inertia turns with the carrier and belongs in the carrier's J). Its coordinate phi_k is its
angle about the path centre relative to the carrier's radial line. With the carrier's
angle theta (omega = dtheta/dt) the pendulum's kinetic energy is

    T_k = m/2 [R^2 omega^2 + l^2 (omega + u_k)^2 + 2 R l omega (omega + u_k) cos phi_k],
    u_k = dphi_k/dt,

and Lagrange's equations of carrier and pendulums (M_k: the torque of the stops and of the
pendulum's damping about its path centre) are

    (J + sum_k m R^2 sin^2 phi_k) alpha = T_ext + sum_k [ m R sin phi_k (R omega^2 cos phi_k
                                   + l (omega + u_k)^2) - (1 + (R/l) cos phi_k) M_k ]
    du_k/dt = -(1 + (R/l) cos phi_k) alpha - (R/l) omega^2 sin phi_k + M_k / (m l^2)

with alpha = domega/dt and T_ext every other torque on the carrier. For small swings at a
steady speed Omega the pendulum is an oscillator of frequency sqrt(R/l) Omega: the tuned
order is n_t = sqrt(R / l), whatever the speed.

The pendulum's reaction depends on the carrier's acceleration (the two share a mass matrix
that is not diagonal), so the kernel solves the carrier's equation itself: it reads T_ext,
the torque the other blocks have put on the carrier (the block is evaluated after every
other block, ``reads_port_torque``), and J, the carrier's own inertia (``port_inertia``),
and adds the torque T_p = J alpha - T_ext, so that the system's J dw/dt = T_ext + T_p gives
the same alpha. The carrier must therefore be a body of its own DOF (not merged by a
constraint), with one absorber block on it, and J excludes the pendulums' mass.

The travel limit is an end stop at |phi_k| = travel: a stiff spring about the path centre,
M_stop = -k_stop (|phi| - travel) sign(phi) - c_stop u (the damping only while it pushes).

Energy: stored, the pendulums' kinetic energy sum_k T_k plus the stops' k_stop (|phi| -
travel)^2 / 2 (the carrier's 1/2 J omega^2 is the system's kinetic energy); dissipated, the
pendulum damping c u^2 and the stop damping.
"""
import math

import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, State
from ..core.jit import jit

# packed layout; the layout appends the carrier's inertia (port_inertia) after it
P_N, P_M, P_R, P_L, P_TRAVEL, P_KSTOP, P_CSTOP, P_C = range(8)
HEAD = 8


@jit
def stop_torque(phi, u, p):
    """(M_stop, V_stop, P_diss): the end stop about the path centre at |phi| = travel, a
    spring k_stop with damping c_stop that only pushes (the no-pull law of the meshes)."""
    d = abs(phi) - p[P_TRAVEL]
    if d <= 0.0:
        return 0.0, 0.0, 0.0
    sgn = 1.0 if phi > 0.0 else -1.0
    Me = -p[P_KSTOP] * d * sgn
    M = Me - p[P_CSTOP] * u
    if M * sgn > 0.0:  # the damping would pull the pendulum onto its stop: no force
        M = 0.0
    return M, 0.5 * p[P_KSTOP] * d * d, (Me - M) * u


@jit
def pendulum_absorber_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    n = int(p[P_N])
    m = p[P_M]
    R = p[P_R]
    l = p[P_L]
    rho = R / l
    J = p[HEAD]  # the carrier's own inertia (port_inertia)
    w = omega[a]
    T_ext = tau[a]  # every other block's torque on the carrier (evaluated before this one)
    num = T_ext
    den = J
    stored = 0.0
    diss = 0.0
    stops = 0.0
    # pass 1: the carrier's acceleration from the Schur complement of the mass matrix
    for k in range(n):
        phi = x[2 * k]
        v = x[2 * k + 1]
        s = math.sin(phi)
        c = math.cos(phi)
        Ms, Vs, Ps = stop_torque(phi, v, p)
        Mk = Ms - p[P_C] * v
        num += m * R * s * (R * w * w * c + l * (w + v) * (w + v)) - (1.0 + rho * c) * Mk
        den += m * R * R * s * s
        wv = w + v
        stored += 0.5 * m * (R * R * w * w + l * l * wv * wv + 2.0 * R * l * w * wv * c) + Vs
        diss += p[P_C] * v * v + Ps
        stops += Ms
    alpha = num / den
    # pass 2: the pendulums' accelerations relative to the carrier
    amax = 0.0
    for k in range(n):
        phi = x[2 * k]
        v = x[2 * k + 1]
        s = math.sin(phi)
        c = math.cos(phi)
        Ms, _, _ = stop_torque(phi, v, p)
        Mk = Ms - p[P_C] * v
        dx[2 * k] = v
        dx[2 * k + 1] = -(1.0 + rho * c) * alpha - rho * w * w * s + Mk / (m * l * l)
        if abs(phi) > abs(amax):
            amax = phi
    T = J * alpha - T_ext
    tau[a] += T
    y[0] = T
    y[1] = alpha
    y[2] = x[0]
    y[3] = amax
    y[4] = stops
    e[0] = stored
    e[1] = diss
    e[2] = 0.0


class PendulumAbsorber(Block):
    name = "pendulum_absorber"
    summary = ("Centrifugal pendulum absorber: point pendulums on circular paths hinged on a "
               "rotating carrier, tuned order sqrt(R / l), travel limited by end stops.")
    equation = (
        "pendulum k: point mass m on a circle of radius l about a point at radius R from the\n"
        "    carrier's axis; phi_k its angle relative to the carrier, u_k = dphi_k/dt\n"
        "tuned order n_t = sqrt(R / l)  (give order or length: l = R / n_t^2)\n"
        "kinetic energy T_k = m/2 [R^2 w^2 + l^2 (w + u_k)^2 + 2 R l w (w + u_k) cos phi_k]\n"
        "carrier (own inertia J, every other torque T_ext, acceleration alpha):\n"
        "    (J + sum m R^2 sin^2 phi_k) alpha = T_ext + sum [m R sin phi_k (R w^2 cos phi_k\n"
        "        + l (w + u_k)^2) - (1 + (R/l) cos phi_k) M_k]\n"
        "pendulums: du_k/dt = -(1 + (R/l) cos phi_k) alpha - (R/l) w^2 sin phi_k\n"
        "    + M_k / (m l^2)\n"
        "M_k = -c u_k + M_stop: end stop at |phi_k| = travel,\n"
        "    M_stop = -k_stop (|phi| - travel) sign(phi) - c_stop u_k (only while it pushes)\n"
        "torque on the carrier T_p = J alpha - T_ext\n"
        "small swings at a steady speed Omega: natural frequency n_t Omega\n"
        "stored energy: sum T_k + k_stop (|phi_k| - travel)^2 / 2 (beyond the stop)\n"
        "dissipated power: c u_k^2 + the stop damping's power >= 0\n"
        "the carrier must be a body of its own DOF, J without the pendulums' mass"
    )
    ports = (Flange("carrier", "body the pendulums are hinged on (its own DOF; its J "
                    "without the pendulums)"),)
    params = (
        Param("count", "1", "number N of pendulums (one pair of states each)", default=2,
              low=1, high=64, kind="int", typical=(1, 8)),
        Param("mass", "kg", "mass m of one pendulum", low=0.0, low_open=True,
              typical=(0.01, 5.0)),
        Param("radius", "m", "radius R of the pendulum's path centre (the hinge of a simple "
              "pendulum) from the carrier's axis", low=0.0, low_open=True,
              typical=(0.01, 0.5)),
        Param("order", "1", "tuned order n_t = sqrt(R / l) (give order or length)",
              default=None, low=0.0, low_open=True, typical=(0.5, 12.0)),
        Param("length", "m", "effective length l: the radius of the path of the pendulum's "
              "centre of mass (give length or order)", default=None, low=0.0,
              low_open=True, typical=(1e-3, 0.5)),
        Param("travel", "rad", "travel limit: |phi| at which a pendulum meets its end stop",
              default=math.pi / 4, low=0.0, high=math.pi, low_open=True,
              typical=(0.05, 2.0)),
        Param("k_stop", "N*m/rad", "end-stop stiffness about the path centre", default=1.0e4,
              low=0.0, low_open=True, typical=(1.0, 1e8)),
        Param("c_stop", "N*m*s/rad", "end-stop damping about the path centre (no pull)",
              default=0.0, low=0.0, typical=(1e-6, 100.0)),
        Param("c", "N*m*s/rad", "viscous damping of each pendulum's motion relative to the "
              "carrier, about its path centre", default=0.0, low=0.0, typical=(1e-9, 1.0)),
    )
    outputs = (
        Output("torque", "N*m", "torque T_p of the pendulums on the carrier"),
        Output("alpha", "rad/s^2", "the carrier's angular acceleration"),
        Output("angle", "rad", "angle phi of the first pendulum relative to the carrier"),
        Output("angle_max", "rad", "the angle of largest magnitude among the pendulums"),
        Output("stop_torque", "N*m", "sum of the end-stop torques M_stop on the pendulums"),
    )
    kernel = pendulum_absorber_kernel
    port_inertia = True
    reads_port_torque = True

    @classmethod
    def resolve(cls, values):
        order, length = values.get("order"), values.get("length")
        if (order is None) == (length is None):
            raise ParamError("order", "give the tuned order or the length (one of them)")
        R = values["radius"]
        if length is None:
            length = R / (order * order)
        return dict(values, _length=length, _order=math.sqrt(R / length))

    @classmethod
    def pack(cls, values):
        return np.array([float(values["count"]), values["mass"], values["radius"],
                         values["_length"], values["travel"], values["k_stop"],
                         values["c_stop"], values["c"]], dtype=np.float64)

    @classmethod
    def internal_states(cls, values):
        out = []
        for k in range(int(values["count"])):
            out.append(State(f"phi[{k}]", "rad", f"angle of pendulum {k} relative to the "
                             "carrier", scale=1e-2))
            out.append(State(f"phidot[{k}]", "rad/s", f"angular speed of pendulum {k} "
                             "relative to the carrier", scale=1.0))
        return out

    @classmethod
    def speed_ratio(cls, values):
        return None
