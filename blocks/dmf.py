"""Arc-spring damper of a dual-mass flywheel (DMF): a multi-stage spring between the primary
and the secondary flywheel mass and a friction torque that grows with the centrifugal load
of the arc springs on their channel (docs/physics.md section 16).

The arc springs ride in a grease-filled channel of the primary mass. Spinning with it at
omega_p, each spring of mass m_s whose centre of mass runs at radius r_s presses outward on
the channel with N = m_s r_s omega_p^2; when the springs slide along the channel this gives
a friction torque mu N r_c per spring. Lumped form (the whole spring slides with the full
relative angle): T_f,max = T_0 + n mu m_s r_s r_c omega_p^2 (Schaper, Sawodny, Mahl & Blessing
2009, ACC, take the distributed form of the same load; see docs/physics.md section 16 for
what the lumped form leaves out). T_0 is the speed-independent basic friction.

The spring characteristic and the stage bookkeeping are those of the clutch damper
(:func:`rattle.blocks.damper.characteristic`, its packed table follows this block's header);
the friction is the damper's elasto-plastic element (:func:`~rattle.blocks.damper.
elastoplastic_step`) with a sliding level that changes with omega_p. One bristle stiffness
k_stick serves every speed, so the stored bristle energy k_stick z^2 / 2 depends on z alone
and the ledger stays exact while omega_p changes.
"""
import numpy as np

from ..core.block import Block, Flange, Output, Param, ParamError, State
from ..core.jit import jit
from .damper import ClutchDamper, characteristic, elastoplastic_step

COUPLINGS = ("arc_springs", "locked")

# packed layout: header, then the clutch damper's packed characteristic
P_FRICTION, P_T0, P_CW, P_KH, P_BETA = range(5)
HEAD = 5


@jit
def friction_level(omega_p, p):
    """Sliding friction torque T_f,max = T_0 + c_w omega_p^2, c_w = n mu m_s r_s r_c (N m)."""
    return p[P_T0] + p[P_CW] * omega_p * omega_p


@jit
def arc_spring_damper_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    a = ports[0]
    b = ports[1]
    phi = theta[a] - theta[b]
    phidot = omega[a] - omega[b]
    Ts, V, _, stage, pen = characteristic(phi, p[HEAD:])
    level = friction_level(omega[a], p)
    Tf = 0.0
    stored = V
    diss = 0.0
    if p[P_FRICTION] > 0.0:
        kh = p[P_KH]
        # sliding bristle deflection at this primary speed: level / kh
        dx[0], _, Tf, Vz, diss = elastoplastic_step(x[0], phidot, level / kh, kh, p[P_BETA])
        stored = V + Vz
    T = Ts + Tf
    tau[a] -= T
    tau[b] += T
    y[0] = T
    y[1] = phi
    y[2] = Ts
    y[3] = Tf
    y[4] = level
    y[5] = stage
    e[0] = stored
    e[1] = diss
    e[2] = 0.0


def _stage_rows(value, field):
    """Rows [angle_end, k] in SI, as the clutch damper's rows [angle_end, k, 0]."""
    from ..core.units import to_si

    if not isinstance(value, (list, tuple)) or not value:
        raise ParamError(field, "expected a list of [angle_end, k] rows")
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)) or len(row) != 2:
            raise ParamError(f"{field}[{i}]", "expected a row [angle_end, k]")
        try:
            rows.append([to_si(row[0], "rad"), to_si(row[1], "N*m/rad"), 0.0])
        except ValueError as exc:
            raise ParamError(f"{field}[{i}]", str(exc)) from None
    return rows


class ArcSpringDamper(Block):
    name = "arc_spring_damper"
    summary = ("Dual-mass flywheel arc springs: multi-stage spring between primary and "
               "secondary mass, friction from the springs' centrifugal load on their channel.")
    equation = (
        "phi = theta_primary - theta_secondary,  phidot = omega_primary - omega_secondary\n"
        "T = T_spring(phi) + T_f;  torque -T on the primary, +T on the secondary\n"
        "stages (drive phi > 0, coast phi < 0 mirrored; rows [angle_end, k]):\n"
        "    T_spring = sum over the stages below of k_j (a_j - a_j-1) + k_i (|phi| - a_i-1)\n"
        "    in stage i (a_i-1 <= |phi| < a_i, a_0 = 0), sign of phi; continuous at the knees;\n"
        "    beyond the last stage the end stop: + k_stop (|phi| - a_n)\n"
        "friction level (centrifugal load N = m_s r_s omega_p^2 of each of n springs):\n"
        "    T_f,max = T_0 + n mu m_s r_s r_c omega_primary^2\n"
        "elasto-plastic friction (Dupont et al. 2002), bristle deflection z:\n"
        "    z_ss = T_f,max / k_stick,  T_f = k_stick z\n"
        "    dz/dt = phidot (1 - alpha(z, phidot) sign(phidot) z / z_ss)\n"
        "    alpha = 0 for sign(phidot) z <= 0 or |z| <= breakaway z_ss (sticks), rising\n"
        "    smoothly to 1 at |z| = z_ss: Coulomb friction +-T_f,max while sliding\n"
        "coupling locked: primary and secondary are one body (a single-mass flywheel)\n"
        "stored energy: integral_0^phi T_spring dphi + k_stick z^2 / 2\n"
        "dissipated power: k_stick alpha |phidot| z^2 / z_ss >= 0"
    )
    ports = (Flange("primary", "primary mass (engine side, carries the spring channel)"),
             Flange("secondary", "secondary mass (clutch side)"))
    params = (
        Param("drive_stages", "", "drive stages (phi > 0), rows [angle_end (rad, or e.g. "
              "'30 deg'), k (N m/rad)], angle_end increasing; stage i spans angle_end of row "
              "i-1 (0 for the first) to its own", default=None, kind="table"),
        Param("coast_stages", "", "coast stages (phi < 0), rows like drive_stages with "
              "angle_end as positive magnitudes; mirrors drive_stages if not given",
              default=None, kind="table"),
        Param("k_stop", "N*m/rad", "end-stop stiffness beyond the last stage (springs "
              "blocked); if not given the last stage's stiffness continues", default=None,
              low=0.0, typical=(100.0, 1e7)),
        Param("mu", "1", "friction coefficient between the arc springs and their channel",
              default=0.0, low=0.0, typical=(0.01, 1.0)),
        Param("spring_mass", "kg", "mass m_s of one arc spring", default=0.0, low=0.0,
              typical=(0.01, 5.0)),
        Param("spring_radius", "m", "radius r_s of an arc spring's centre of mass",
              default=0.0, low=0.0, typical=(0.01, 0.5)),
        Param("channel_radius", "m", "radius r_c at which the springs bear on the channel",
              default=0.0, low=0.0, typical=(0.01, 0.5)),
        Param("springs", "1", "number n of arc springs (in parallel around the flywheel)",
              default=2.0, low=1.0, typical=(1.0, 16.0)),
        Param("base_friction", "N*m", "speed-independent basic friction torque T_0",
              default=0.0, low=0.0, typical=(0.01, 500.0)),
        Param("k_stick", "N*m/rad", "stiffness of the stuck friction contact (bristle): the "
              "friction slides at z_ss = T_f,max / k_stick", default=1.0e5, low=0.0,
              low_open=True, typical=(100.0, 1e9)),
        Param("breakaway", "1", "z_ba / z_ss, the fraction of the sliding deflection below "
              "which the friction sticks (purely elastic)", default=0.7, low=0.0, high=1.0,
              high_open=True),
        Param("coupling", "1", "arc_springs: the damper as above; locked: primary and "
              "secondary move as one body (a single-mass flywheel of their summed inertia)",
              default="arc_springs", kind="choice", choices=COUPLINGS),
    )
    outputs = (
        Output("torque", "N*m", "transmitted torque T (positive when the primary drives)"),
        Output("angle", "rad", "relative angle phi = theta_primary - theta_secondary"),
        Output("spring_torque", "N*m", "spring torque T_spring(phi)"),
        Output("friction_torque", "N*m", "friction torque T_f"),
        Output("friction_level", "N*m", "sliding friction torque T_f,max at this speed"),
        Output("stage", "1", "active stage: +i drive stage i, -i coast stage i, +-(n+1) on "
               "the end stop, 0 at phi = 0; a knee belongs to the outer stage"),
    )
    kernel = arc_spring_damper_kernel

    @classmethod
    def resolve(cls, values):
        if values.get("drive_stages") is None:
            raise ParamError("drive_stages", "give the drive stages, rows [angle_end, k]")
        drive = _stage_rows(values["drive_stages"], "drive_stages")
        coast = None
        if values.get("coast_stages") is not None:
            coast = _stage_rows(values["coast_stages"], "coast_stages")
        # the clutch damper checks the rows and builds the curve; its own friction is off
        curve = ClutchDamper.resolve(dict(
            drive_stages=drive, coast_stages=coast, loading_curve=None, unloading_curve=None,
            k_stop=values.get("k_stop"), c_stop=0.0, hysteresis="tanh", omega_eps=1.0,
            z_max=1.0, breakaway=0.5))
        cw = (values["springs"] * values["mu"] * values["spring_mass"]
              * values["spring_radius"] * values["channel_radius"])
        friction = cw > 0.0 or values["base_friction"] > 0.0
        if cw > 0.0 and not values["base_friction"] > 0.0:
            raise ParamError("base_friction", "the friction state needs a sliding torque > 0 "
                             "at standstill: give a base_friction > 0 (or mu: 0 and "
                             "base_friction: 0 for no friction)")
        return dict(values, _curve=ClutchDamper.pack(curve), _cw=cw, _friction=friction)

    @classmethod
    def pack(cls, values):
        head = np.zeros(HEAD)
        head[P_FRICTION] = 1.0 if values["_friction"] else 0.0
        head[P_T0] = values["base_friction"]
        head[P_CW] = values["_cw"]
        head[P_KH] = values["k_stick"]
        head[P_BETA] = values["breakaway"]
        return np.concatenate([head, values["_curve"]]).astype(np.float64)

    @classmethod
    def internal_states(cls, values):
        if not values.get("_friction") or values.get("coupling") == "locked":
            return []
        z_scale = max(values["base_friction"], 1e-3) / values["k_stick"]
        return [State("z", "rad", "bristle deflection of the arc-spring friction",
                      scale=z_scale)]

    @classmethod
    def constraint_ratio(cls, values):
        return 1.0 if values["coupling"] == "locked" else None

    @classmethod
    def speed_ratio(cls, values):
        return 1.0
