"""Dry friction clutch between two bodies: Coulomb friction with a static level above the
kinetic one, the clamp force a constant times a signal input (pedal, actuator); docs/physics.md
section 15.

The contact is the elasto-plastic friction state of Dupont, Hayward, Armstrong & Altpeter
(2002) that the clutch damper uses (blocks/damper.py), written per unit of normal force as
in the normalised LuGre and Dahl models: the bristle deflection z (rad) carries the torque
T_s z / z_max, T_s = mu_s F_n R_eff n the static capacity, so its stiffness grows with the
clamp force and the deflection at breakaway is z_max whatever the clamp force. That keeps
the law free of stiffness as F_n -> 0 (an open clutch transmits exactly nothing) and bounds
the relative angle of a stuck clutch by z_max under any load it holds.

While stuck (|z| below the breakaway deflection beta z_ss) the bristle is purely elastic: the
two bodies turn as one but for the bristle twist |z| = |T| z_max / T_s, which does not drift
under any motion that keeps it below breakaway. It slides when the torque reaches the static
capacity, and then carries mu(slip) F_n R_eff n with the sign of the slip speed: the
sliding deflection z_ss = z_max mu(slip) / mu_s, mu(slip) falls from mu_s to the kinetic
level over the Stribeck speed v_s.

Sliding, the bristle relaxes to z_ss within a relative rotation of about z_ss: at a slip
speed |w| that is a rate |w| / z_ss, which bounds an explicit solver's step (about
3 z_ss / |w|); choose z_max for the largest slip speed.

Energy: stored T_s z^2 / (2 z_max), dissipated the rest of the power the contact takes.
A clamp force that changes in time changes the stored energy by
(dF_n/dt) mu_s R_eff n z^2 / (2 z_max), the work of the actuator on the bristle, which the
block cannot see: at most mu_s R_eff n z_max / 2 per newton of clamp-force change.
"""
import math

import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, Signal, State
from ..core.jit import jit
from .damper import elastoplastic_step
from .sources import interp_table, parse_table

# packed layout: header, then an optional kinetic-friction table (n speeds, n values);
# the layout appends the two port inertias (port_inertia) after it
P_MU_S, P_MU_K, P_V_S, P_R, P_N, P_ZMAX, P_BETA, P_ZETA, P_FN, P_NTAB = range(10)
HEAD = 10


@jit
def friction_coefficient(w, p):
    """mu(w) = mu_kin(|w|) + (mu_s - mu_kin(|w|)) exp(-(w / v_s)^2); mu_kin = mu_k or the
    table of |w| (linear, held at the ends)."""
    n = int(p[P_NTAB])
    aw = abs(w)
    mu_kin = p[P_MU_K] if n == 0 else interp_table(aw, p, HEAD, n)
    s = w / p[P_V_S]
    return mu_kin + (p[P_MU_S] - mu_kin) * math.exp(-s * s)


@jit
def friction_clutch_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    w = omega[a] - omega[b]  # slip speed
    Fn = p[P_FN] * max(u[0], 0.0)  # a clutch cannot pull its plates together
    T_s = p[P_MU_S] * Fn * p[P_R] * p[P_N]  # static capacity
    z_max = p[P_ZMAX]
    k = T_s / z_max  # bristle stiffness, proportional to the clamp force
    z_ss = z_max * friction_coefficient(w, p) / p[P_MU_S]
    dx[0], al, Tz, Vz, diss_z = elastoplastic_step(x[0], w, z_ss, k, p[P_BETA])
    # damping of the stuck mode at a fixed ratio: c = 2 zeta sqrt(k J_eq) of the two DOFs
    Ja = p[p.shape[0] - 2]
    Jb = p[p.shape[0] - 1]
    if Ja > 0.0 and Jb > 0.0:
        J_eq = Ja * Jb / (Ja + Jb)
    else:
        J_eq = Ja + Jb  # one side fixed: the other side's inertia
    c = 2.0 * p[P_ZETA] * math.sqrt(k * J_eq)
    T = Tz + c * (1.0 - al) * w  # the damping fades out as the contact slides
    tau[a] -= T
    tau[b] += T
    y[0] = T
    y[1] = w
    y[2] = 1.0 if (al == 0.0 and Fn > 0.0) else 0.0
    y[3] = T_s
    y[4] = Fn
    y[5] = x[0]
    diss = diss_z + c * (1.0 - al) * w * w
    y[6] = diss
    e[0] = Vz
    e[1] = diss  # T w - d/dt(k z^2 / 2) at constant F_n
    e[2] = 0.0


#: the friction law's parameters, shared by both clutches: kinetic, speed-dependent and
#: static friction
FRICTION_PARAMS = (
        Param("mu_k", "1", "kinetic friction coefficient (or give mu_table)", default=None,
              low=0.0, low_open=True, typical=(0.02, 1.5)),
        Param("mu_table", "", "speed-dependent kinetic friction instead of mu_k, rows "
              "[slip speed |w| (rad/s, or \"rpm\"), mu] from 0 up", default=None,
              kind="table"),
        Param("mu_s", "1", "static friction coefficient (breakaway), >= the kinetic one at "
              "zero slip; default the kinetic one at zero slip", default=None, low=0.0,
              low_open=True, typical=(0.02, 2.0)),
)

#: the clamp: force, friction radius, surfaces (T = mu F_n R_eff n)
CLAMP_PARAMS = (
        Param("normal_force", "N", "full clamp force F_max of the pressure plate (diaphragm "
              "spring), at engagement 1", low=0.0, typical=(1.0, 2e5)),
        Param("R_eff", "m", "effective friction radius (uniform wear: (R_o + R_i) / 2)",
              low=0.0, low_open=True, typical=(1e-3, 1.0)),
        Param("n_surfaces", "1", "number of friction surfaces (2 for a single-plate dry "
              "clutch)", default=2.0, low=1.0, typical=(1.0, 40.0)),
)

TORQUE_SLIP = (Output("torque", "N*m", "transmitted torque T (positive when a drives b)"),
               Output("slip", "rad/s", "slip speed w = omega_a - omega_b"))
CAPACITY = Output("capacity", "N*m", "static capacity T_s = mu_s F_n R_eff n")
NORMAL_FORCE = Output("normal_force", "N", "clamp force F_n = normal_force * max(engagement, 0)")


class FrictionClutch(Block):
    name = "friction_clutch"
    summary = ("Dry friction clutch: Coulomb friction with stiction (mu_s >= mu_k), clamp "
               "force times an engagement signal (pedal); sticks elastically, breaks away "
               "at the static capacity.")
    equation = (
        "w = omega_a - omega_b (slip),  F_n = normal_force * max(engagement, 0)\n"
        "T_s = mu_s F_n R_eff n   (static capacity),  T_k = mu(w) F_n R_eff n\n"
        "mu(w) = mu_kin(|w|) + (mu_s - mu_kin(|w|)) exp(-(w / v_s)^2),\n"
        "    mu_kin = mu_k or mu_table(|w|)\n"
        "elasto-plastic bristle z (Dupont et al. 2002), normalised by the clamp force:\n"
        "    k = T_s / z_max,  z_ss = z_max mu(w) / mu_s\n"
        "    dz/dt = w (1 - alpha(z, w) sign(w) z / z_ss)\n"
        "    alpha = 0 for sign(w) z <= 0 or |z| <= breakaway z_ss (stuck: purely elastic),\n"
        "    rising smoothly (sine) to 1 at |z| = z_ss (sliding)\n"
        "T = k z + c (1 - alpha) w,  c = 2 zeta sqrt(k J_eq),  J_eq = J_a J_b / (J_a + J_b)\n"
        "torque -T on a, +T on b (T > 0: a drives b)\n"
        "stuck: |theta_a - theta_b - const| = |z| = |T| z_max / T_s <= z_max (no drift)\n"
        "sliding steadily: T = T_k sign(w); Coulomb as z_max -> 0\n"
        "stored k z^2 / 2; dissipated k alpha |w| z^2 / z_ss + c (1 - alpha) w^2 >= 0\n"
        "    (a clamp force changing in time changes the stored energy by\n"
        "    dF_n/dt mu_s R_eff n z^2 / (2 z_max): the actuator's work, not in the ledger)"
    )
    ports = (Flange("a", "driving side (flywheel / pressure plate)"),
             Flange("b", "driven side (clutch disc)"))
    inputs = (Signal("engagement", "1", "clamp fraction f: F_n = normal_force * max(f, 0) "
                     "(a constant, or wired from e.g. a signal_table of the pedal: 0 "
                     "pressed / open, 1 released / fully clamped)", default=1.0),)
    params = (
        *FRICTION_PARAMS,
        Param("v_s", "rad/s", "Stribeck slip speed over which mu falls from mu_s to the "
              "kinetic level", default=0.1, low=0.0, low_open=True, typical=(1e-5, 100.0)),
        *CLAMP_PARAMS,
        Param("z_max", "rad", "bristle deflection at the static capacity: the largest "
              "relative angle of a stuck clutch", default=1e-3, low=0.0, low_open=True,
              typical=(1e-7, 0.1)),
        Param("breakaway", "1", "z_ba / z_ss: the fraction of the sliding deflection below "
              "which the contact sticks (purely elastic)", default=0.95, low=0.0, high=1.0,
              high_open=True),
        Param("stick_damping", "1", "damping ratio zeta of the stuck mode (bristle against "
              "the two port inertias)", default=0.7, low=0.0, typical=(0.01, 10.0)),
    )
    outputs = (
        *TORQUE_SLIP,
        Output("locked", "1", "1 while the contact sticks (alpha = 0, F_n > 0), else 0"),
        CAPACITY,
        NORMAL_FORCE,
        Output("deflection", "rad", "bristle deflection z"),
        Output("power", "W", "dissipated power (friction heat)"),
    )
    states = (State("z", "rad", "bristle deflection of the friction contact", scale=1e-3),)
    kernel = friction_clutch_kernel
    port_inertia = True

    @classmethod
    def resolve(cls, values):
        v = dict(values)
        if (v.get("mu_k") is None) == (v.get("mu_table") is None):
            raise ParamError("mu_k", "give either mu_k or mu_table")
        if v.get("mu_table") is not None:
            xs, ys = parse_table(v["mu_table"], "rad/s", "1", "mu_table")
            if xs[0] != 0.0:
                raise ParamError("mu_table", "the table must start at slip speed 0")
            if not np.all(ys > 0.0):
                raise ParamError("mu_table", "friction coefficients must be > 0")
            v["_x"], v["_y"] = xs, ys
            mu0 = float(ys[0])
        else:
            mu0 = v["mu_k"]
        if v.get("mu_s") is None:
            v["mu_s"] = mu0
        elif v["mu_s"] < mu0:
            raise ParamError("mu_s", f"static coefficient {v['mu_s']:g} below the kinetic "
                             f"one at zero slip ({mu0:g})")
        return v

    @classmethod
    def pack(cls, values):
        xs = values.get("_x", np.zeros(0))
        ys = values.get("_y", np.zeros(0))
        mu_k = values.get("mu_k")
        head = [values["mu_s"], math.nan if mu_k is None else mu_k, values["v_s"],
                values["R_eff"], values["n_surfaces"], values["z_max"], values["breakaway"],
                values["stick_damping"], values["normal_force"], float(len(xs))]
        return np.concatenate([head, xs, ys]).astype(np.float64)

    @classmethod
    def initial_states(cls, values, theta, omega):
        """A clutch that starts slipping starts on its sliding deflection (it carries the
        kinetic torque at once, as Coulomb friction does); one that starts at zero slip
        starts relaxed."""
        w = float(omega[0] - omega[1])
        if w == 0.0:
            return [0.0]
        mu = friction_coefficient(w, cls.pack(values))  # the kernel's mu(w)
        return [math.copysign(values["z_max"] * mu / values["mu_s"], w)]


# --- the ideal Coulomb clutch: a stick state solved jointly (core/stick.py) ----------------
@jit
def kinetic_coefficient(aw, p):
    """mu_kin(|w|): mu_k, or the table of |w| (linear, held at the ends)."""
    n = int(p[P_NTAB])
    return p[P_MU_K] if n == 0 else interp_table(aw, p, HEAD, n)


@jit
def ideal_clutch_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """The clutch's own part: slip, clamp force, capacity, kinetic level and whether the
    slip is in the stick band. Its torque comes from the stick solve (core/stick.py),
    which runs after every kernel and fills the torque, locked, power and energy entries."""
    a = ports[0]
    b = ports[1]
    w = omega[a] - omega[b]
    Fn = p[P_FN] * max(u[0], 0.0)
    lever = Fn * p[P_R] * p[P_N]
    y[0] = 0.0
    y[1] = w
    y[2] = 0.0
    y[3] = p[P_MU_S] * lever
    y[4] = kinetic_coefficient(abs(w), p) * lever
    y[5] = Fn
    y[6] = 0.0
    y[7] = 1.0 if (abs(w) < p[P_VSTICK] and Fn > 0.0) else 0.0
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


# the ideal clutch packs the friction clutch's header with the stick band in the place of
# the Stribeck speed (it has none: mu_s holds, mu_kin slides)
P_VSTICK = P_V_S


class IdealClutch(Block):
    name = "ideal_clutch"
    summary = ("Ideal Coulomb clutch (Modelica's Clutch): sticks exactly while it can hold, "
               "breaks away at its static capacity, slides at the kinetic torque.")
    equation = (
        "w = omega_a - omega_b (slip),  F_n = normal_force * max(engagement, 0)\n"
        "T_s = mu_s F_n R_eff n (static capacity),  T_k = mu_kin(|w|) F_n R_eff n\n"
        "stuck (|w| < v_stick, F_n > 0, |T_c| <= T_s): T = T_c, the torque that makes the\n"
        "    bodies it holds, with every other stuck clutch's, move as one (solved jointly:\n"
        "    core/stick.py); the slip then stays constant (|w| < v_stick)\n"
        "in the band but |T_c| > T_s (breakaway): T = T_k sign(T_c)\n"
        "sliding (|w| >= v_stick): T = T_k sign(w);  free (F_n = 0): T = 0\n"
        "torque -T on a, +T on b (T > 0: a drives b)\n"
        "dissipated power T w (>= 0 sliding; stuck within T_s v_stick of 0)"
    )
    ports = FrictionClutch.ports
    inputs = FrictionClutch.inputs
    params = (
        *FRICTION_PARAMS,
        Param("v_stick", "rad/s", "stick band: a clamped clutch whose slip is below it "
              "sticks if it can hold (Karnopp); the largest slip of a stuck clutch",
              default=1e-4, low=0.0, low_open=True, typical=(1e-8, 0.1)),
        *CLAMP_PARAMS,
    )
    outputs = (
        *TORQUE_SLIP,
        Output("locked", "1", "1 while the clutch sticks, else 0"),
        CAPACITY,
        Output("kinetic", "N*m", "kinetic torque level T_k = mu_kin(|w|) F_n R_eff n"),
        NORMAL_FORCE,
        Output("power", "W", "dissipated power T w"),
        Output("in_band", "1", "1 while the slip is in the stick band and the clutch clamped"),
    )
    kernel = ideal_clutch_kernel
    stick_constraint = True

    @classmethod
    def resolve(cls, values):
        v = dict(values, z_max=1.0, breakaway=0.5, stick_damping=0.0, v_s=values["v_stick"])
        return FrictionClutch.resolve(v)

    @classmethod
    def pack(cls, values):
        return FrictionClutch.pack(values)
