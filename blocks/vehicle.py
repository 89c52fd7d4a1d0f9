"""Vehicle body loads: aerodynamic drag, grade, and axle loads with load transfer (seed
eq. 25-28, docs/physics.md section 8).

The axle loads depend on the acceleration, which depends on the tyre forces, which depend on
the loads: an algebraic loop. It is broken by a documented physical lag, the pitch and
suspension response: the loads follow a first-order lag of the acceleration, time constant
tau_pitch. The block keeps the lagged speed v_f as its state (d v_f/dt = (v - v_f)/tau_pitch)
and a_est = (v - v_f)/tau_pitch is then the acceleration passed through that lag
(tau_pitch d a_est/dt = a - a_est). The block's outputs depend on states only.

The mass m that weighs (axle loads, load transfer, the grade force) is the block's own
parameter ``m``; without it, the mass of the translational bodies of the body's degree of
freedom (``port_mass``). A wheel joined to the body through a ``rolling`` constraint adds
J / r^2 to the inertia of that degree of freedom (the dynamics) but nothing to the weight.
"""
import math

import numpy as np
from ..core.jit import jit, jit_nrt

from ..core.block import Block, Flange, Output, Param, ParamError, State, TRANS


@jit_nrt
def axle_loads(m, g, grade, a, L_a, L_b, H):
    """Front and rear axle loads from the moment balance about the contact points.

    F_zf = (L_b m g cos(grade) - m (a + g sin(grade)) H) / (L_a + L_b)
    F_zr = (L_a m g cos(grade) + m (a + g sin(grade)) H) / (L_a + L_b)
    On level road this is seed eq. 27-28; on a grade the component of gravity along the
    road acts at the centre of gravity like the inertia force m a and transfers load too.
    Aerodynamic pitching moment and the height of the drag force are neglected, as in the
    seed. F_zf + F_zr = m g cos(grade) always.
    """
    wheelbase = L_a + L_b
    along = m * (a + g * math.sin(grade)) * H
    normal = m * g * math.cos(grade)
    return (L_b * normal - along) / wheelbase, (L_a * normal + along) / wheelbase


@jit
def vehicle_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """Force -F_w - m g sin(grade) on the body, F_w = 1/2 rho_a C_D A v |v|;
    d v_f/dt = a_est = (v - v_f) / tau_pitch; outputs the axle loads at a_est."""
    body = ports[0]
    C_D = p[0]
    A = p[1]
    rho_a = p[2]
    L_a = p[3]
    L_b = p[4]
    H = p[5]
    grade = p[6]
    g = p[7]
    tau_pitch = p[8]
    m = p[9]  # the vehicle's mass, or NaN: then the DOF's translational mass (port_mass)
    if math.isnan(m):
        m = p[10]
    v = omega[body]
    pos = theta[body]
    F_w = 0.5 * rho_a * C_D * A * v * abs(v)  # eq. 26 with the sign of v
    F_g = m * g * math.sin(grade)  # along the road, downhill for grade > 0
    tau[body] -= F_w + F_g
    a_est = (v - x[0]) / tau_pitch
    dx[0] = a_est
    F_zf, F_zr = axle_loads(m, g, grade, a_est, L_a, L_b, H)
    y[0] = F_zf
    y[1] = F_zr
    y[2] = a_est
    y[3] = F_w
    y[4] = v
    # gravity is potential: m g sin(grade) x; drag takes F_w v = 1/2 rho C_D A |v|^3 >= 0;
    # the lag state is a signal filter and carries no energy
    e[0] = F_g * pos
    e[1] = F_w * v
    e[2] = 0.0


class Vehicle(Block):
    name = "vehicle"
    summary = "Vehicle body: aero drag, grade force, axle loads with lagged load transfer."
    equation = (
        "forces on the body: -F_w - m g sin(grade),  F_w = 1/2 rho_a C_D A v |v|  (eq. 26)\n"
        "lag (pitch/suspension):  d v_f/dt = (v - v_f) / tau_pitch,\n"
        "    a_est = (v - v_f) / tau_pitch   (= first-order lag of the acceleration)\n"
        "axle loads (eq. 27-28, moment balance about the contact points):\n"
        "    F_zf = (L_b m g cos(grade) - m (a_est + g sin(grade)) H) / (L_a + L_b)\n"
        "    F_zr = (L_a m g cos(grade) + m (a_est + g sin(grade)) H) / (L_a + L_b)\n"
        "    (on a grade, gravity along the road transfers load like m a; at grade 0 this is\n"
        "    the seed's form; the drag's pitching moment is neglected as in the seed)\n"
        "m: the parameter m, else the inertia of the body's degree of freedom (from the\n"
        "    layout); give m when a wheel is merged into the body (rolling constraint): its\n"
        "    J / r^2 moves with the body but does not weigh on the axles\n"
        "lag error: |a - a_est| <= tau_pitch max|da/dt| once the start has decayed\n"
        "energy: stored m g sin(grade) x (x the body position), dissipated F_w v >= 0\n"
        "initial v_f: 0 by default; a car that starts moving needs\n"
        "    initial: {VEHICLE: {v_f: V0}} or a_est starts at V0 / tau_pitch"
    )
    ports = (Flange("body", "vehicle mass body", kind=TRANS),)
    params = (
        Param("C_D", "1", "aerodynamic drag coefficient", default=0.3, low=0.0,
              typical=(0.1, 1.5)),
        Param("A", "m^2", "frontal area", default=2.2, low=0.0, typical=(0.5, 15.0)),
        Param("rho_a", "kg/m^3", "air density", default=1.2, low=0.0, typical=(0.5, 1.5)),
        Param("L_a", "m", "distance from the centre of gravity to the front axle",
              low=0.0, typical=(0.2, 10.0)),
        Param("L_b", "m", "distance from the centre of gravity to the rear axle", low=0.0,
              typical=(0.2, 10.0)),
        Param("H", "m", "height of the centre of gravity above the road", default=0.55,
              low=0.0, typical=(0.1, 3.0)),
        Param("grade", "rad", "road grade angle, > 0 uphill (e.g. '3 deg')", default=0.0,
              low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True,
              typical=(-0.5, 0.5)),
        Param("g", "m/s^2", "gravitational acceleration", default=9.81, low=0.0,
              typical=(9.7, 9.9)),
        Param("m", "kg", "vehicle mass that weighs on the axles, transfers load and feels "
              "the grade (default: the mass of the translational bodies of its degree of "
              "freedom, without the J / r^2 of wheels merged into it)", default=None, low=0.0,
              low_open=True, typical=(50.0, 1e5)),
        Param("tau_pitch", "s", "time constant of the load transfer (pitch and suspension "
              "response); breaks the loop acceleration -> loads -> tyre forces",
              default=0.1, low=0.0, low_open=True, typical=(1e-3, 2.0)),
    )
    states = (State("v_f", "m/s", "speed passed through the pitch lag (set it to the "
                    "initial speed of a moving car)", scale=1.0),)
    outputs = (
        Output("load_front", "N", "front axle load F_zf"),
        Output("load_rear", "N", "rear axle load F_zr"),
        Output("acceleration", "m/s^2", "lagged acceleration a_est that sets the loads"),
        Output("aero_force", "N", "aerodynamic drag F_w (> 0 opposes forward motion; the "
               "body gets -F_w)"),
        Output("speed", "m/s", "vehicle speed v"),
    )
    kernel = vehicle_kernel
    feedthrough = False
    port_mass = True

    @classmethod
    def resolve(cls, values):
        if not values["L_a"] + values["L_b"] > 0.0:
            raise ParamError("L_b", "the wheelbase L_a + L_b must be > 0")
        return values

    @classmethod
    def initial_states(cls, values, theta, omega):
        """v_f = v at the start, so that a moving car starts with a_est = 0. For a core hook
        that sets internal states from the initial port speeds (not in core yet: until then
        give ``initial: {VEHICLE: {v_f: V0}}``)."""
        return [float(omega[0])]

    @classmethod
    def pack(cls, values):
        m = values.get("m")
        return np.array([values[k] for k in ("C_D", "A", "rho_a", "L_a", "L_b", "H",
                                             "grade", "g", "tau_pitch")]
                        + [math.nan if m is None else m], dtype=np.float64)


# --- road load without the vehicle block -------------------------------------------------
@jit
def road_load_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """F = -(f_r m g cos(grade) tanh(v / v_s) + m g sin(grade)) on the body."""
    body = ports[0]
    f_r = p[0]
    m = p[1]
    grade = p[2]
    g = p[3]
    v_s = p[4]
    v = omega[body]
    F_r = f_r * m * g * math.cos(grade) * math.tanh(v / v_s)  # has the sign of v
    F_g = m * g * math.sin(grade)  # along the road, downhill for grade > 0
    F = -(F_r + F_g)
    tau[body] += F
    y[0] = F
    y[1] = F_r
    y[2] = F_g
    # as the vehicle block: gravity is potential (m g sin(grade) x), rolling takes F_r v >= 0
    e[0] = F_g * theta[body]
    e[1] = F_r * v
    e[2] = 0.0


class RoadLoad(Block):
    name = "road_load"
    summary = "Rolling resistance and grade force on a translational body (no vehicle block)."
    equation = (
        "F = -(f_r m g cos(grade) tanh(v / v_s) + m g sin(grade))   on the body\n"
        "    grade > 0 uphill, as in the vehicle block; tanh: a regularised sign(v), so the\n"
        "    rolling force goes through zero at standstill (a car at rest on a grade rolls\n"
        "    back: this is no holding brake)\n"
        "energy: stored m g sin(grade) x (x the body position), dissipated\n"
        "    f_r m g cos(grade) tanh(v / v_s) v >= 0\n"
        "For a model without the vehicle block. With it, do not give both a grade (the\n"
        "    vehicle block has its own grade force), and with lugre_tire blocks the rolling\n"
        "    resistance is already their moment f_rr F_n r on the wheels"
    )
    ports = (Flange("body", "translational body (vehicle mass)", kind=TRANS),)
    params = (
        Param("f_r", "1", "rolling-resistance coefficient (passenger car tyres about "
              "0.010-0.015)", low=0.0, typical=(1e-3, 0.1)),
        Param("m", "kg", "mass that weighs on the road", low=0.0, low_open=True,
              typical=(50.0, 1e5)),
        Param("grade", "rad", "road grade angle, > 0 uphill (e.g. '3 deg')", default=0.0,
              low=-math.pi / 2, high=math.pi / 2, low_open=True, high_open=True,
              typical=(-0.5, 0.5)),
        Param("g", "m/s^2", "gravitational acceleration", default=9.81, low=0.0,
              typical=(9.7, 9.9)),
        Param("v_s", "m/s", "speed scale of the tanh sign regularisation", default=0.01,
              low=0.0, low_open=True, typical=(1e-4, 1.0)),
    )
    outputs = (
        Output("force", "N", "force F on the body"),
        Output("rolling_force", "N", "rolling resistance f_r m g cos(grade) tanh(v / v_s) "
               "(> 0 opposes forward motion)"),
        Output("grade_force", "N", "gravity along the road m g sin(grade) (> 0 downhill)"),
    )
    kernel = road_load_kernel

    @classmethod
    def pack(cls, values):
        return np.array([values[k] for k in ("f_r", "m", "grade", "g", "v_s")],
                        dtype=np.float64)
