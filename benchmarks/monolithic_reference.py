"""A monolithic hand-written numba model of the built-in reference car, and a DOPRI5 for it.

What this is
    The built-in reference model (``models/reference.yaml``: flywheel and engine, clutch
    damper, two-shaft five-speed gearbox with its idle gears, drags and oil, final drive,
    half shafts, wheels, LuGre tyres with distributed patches, vehicle body) written as
    what a careful engineer would write by hand for this one car: ONE flat right-hand side
    ``rhs`` with explicit variables per body and explicit code per element (which torque
    goes on which body, oil -> drags, vehicle -> tyre loads), no per-block dispatch, no
    index table, no outputs and no energy ledger; and a plain DOPRI5 ``dopri5`` (Dormand-
    Prince 5(4), FSAL) with the framework's error test and step control but no events, no
    dense output and no samples. It measures the framework's overhead: same equations, same
    state vector, same error test.

    The non-trivial physics is taken from the blocks' own numba helpers (``engine_torque``,
    the damper's ``characteristic`` and ``elastoplastic_alpha``, ``mesh_force``,
    ``walther_viscosity``, ``oil_density``, ``palmgren_magnitude``, ``churning_magnitude``,
    ``stribeck``, ``rolling_moment``, ``axle_loads``) with their parameters unpacked once in
    ``build``; the wiring is written out here. ``rhs`` is compiled without reference counting
    (``_nrt=False``), as rattle's generated rhs is: with it, the arrays it hands to those
    helpers cost about 100 ns of reference counts per call (385 against 282 ns; the C
    reference's measurement, benchmarks/README.md), which had made the hand-written model
    look slower than it is.

State vector
    Exactly the framework's layout (``rattle.core.system.build_layout``): the DOF angles
    (car: position), the DOF speeds, the internal states (clutch bristle ``z``, vehicle
    ``v_f``, 8 + 8 tyre patch deflections), then the two ledger states, whose derivatives
    ``rhs`` sets to 0 (they are bookkeeping, not physics). So a state or a derivative can be
    compared entry by entry with the framework's generated rhs (called from Python through
    ``rattle.core.abi.array_functions``); they agree to rounding (the
    torques on a body are summed in another order, and the tyre patch multiplies by 1/h).

Gear
    The engaged synchroniser (``gear``, default 1) is merged into one DOF by the framework
    and has no kernel. ``rhs`` reads each body's DOF from ``idx`` (built from the layout),
    and writes all five synchronisers as their open-state drag with a coefficient that
    ``build`` sets to 0 for the engaged (merged) one, so one compiled ``rhs`` serves every
    gear with rigid synchronisers. ``build`` checks the layout against what ``rhs`` assumes
    (block names, types, connections, wiring, unit ratios, state offsets) and raises
    ``ValueError`` otherwise.

Use
    ::

        import sys; sys.path.insert(0, "benchmarks")
        import monolithic_reference as mr
        arr = mr.build(lay)                  # lay, mod = rattle.core.run.prepare(model)
        mr.rhs(t, y, dy, *mr.rhs_args(arr))
        steps, rejected, nfev = mr.dopri5(y, t0, t1, h0, hmax, rtol, atol, rel, 0.9, 0.2,
                                          5.0, 0.0, *mr.rhs_args(arr))

    ``python benchmarks/monolithic_reference.py`` checks the derivatives against the
    framework's, times both right-hand sides and a 0.3 s launch with both integrators.
    Importing the module has no side effects (nothing is built or compiled until called).
"""
import math
import time

import numpy as np
from numba import njit

from rattle.blocks.damper import (P_BETA, P_CSTOP, P_KH, P_KLEFT, P_KRIGHT, P_MODEL,
                                  characteristic, elastoplastic_alpha)
from rattle.blocks.drag import RPM_PER_RAD_S, churning_magnitude, palmgren_magnitude
from rattle.blocks.engine import engine_torque
from rattle.blocks.mesh import mesh_force
from rattle.blocks.oil import oil_density, walther_viscosity
from rattle.blocks.tire import N_HEAD, rolling_moment, stribeck
from rattle.blocks.vehicle import axle_loads

# ---------------------------------------------------------------------------------------
# idx (int64): the DOF of each body (the housing is fixed and has none), then sizes and
# state offsets
BODIES = ("flywheel", "hub", "P1", "P0", "P2", "S2", "S3", "P3", "P4", "P5", "FD1", "S1",
          "G3", "G4", "G5", "G1", "G2", "FD2", "front_wheels", "rear_wheels", "car")
(B_FW, B_HUB, B_P1, B_P0, B_P2, B_S2, B_S3, B_P3, B_P4, B_P5, B_FD1, B_S1, B_G3, B_G4, B_G5,
 B_G1, B_G2, B_FD2, B_WF, B_WR, B_CAR) = range(21)
I_ND, I_XCL, I_XVF, I_XTF, I_NTF, I_XTR, I_NTR, I_LED = range(21, 29)
N_IDX = 29

# c (float64): scalar parameters, by element
(S_IN0, S_IN1, S_IN2, S_IN3, S_IN4, S_OUT0, S_OUT1, S_OUT2, S_OUT3,
 S_HALF) = range(0, 20, 2)  # k, c
M_1, M_2, M_3, M_4, M_5, M_FD = range(20, 62, 7)  # R_a, R_b, k, c, b/2, law, arm on a
SY_1, SY_2, SY_3, SY_4, SY_5 = range(62, 67)  # open drag coefficient (0: engaged)
C_THROTTLE = 67
C_OIL = 68  # T, A, B, rho_ref, T_rho_ref, expansion
C_VEH = 74  # 1/2 rho_a C_D A, m g sin(grade), m, g, grade, L_a, L_b, H, tau_pitch
BR_G1, BR_G2, BR_P3, BR_P4, BR_P5 = range(83, 98, 3)  # c_high, T_low, omega_eps
C_SH_G2 = 98  # geometry coefficient of the oil film (times eta)
T_FRONT, T_REAR = 99, 110  # r, sigma0, sigma1, sigma2, mu_c, mu_s, v_s, lambda, N/L,
# f_rr, omega_eps (11 each)
N_C = 121

# the blocks rhs writes out, by name: type and connections (port order of the block)
SPRINGS = (("in_0", "hub", "P1", S_IN0), ("in_1", "P1", "P0", S_IN1),
           ("in_2", "P0", "P2", S_IN2), ("in_3", "P2", "S2", S_IN3),
           ("in_4", "S2", "S3", S_IN4), ("out_0", "FD1", "S1", S_OUT0),
           ("out_1", "S1", "G3", S_OUT1), ("out_2", "G3", "G4", S_OUT2),
           ("out_3", "G4", "G5", S_OUT3), ("halfshafts", "FD2", "front_wheels", S_HALF))
MESHES = (("mesh1", "P1", "G1", M_1), ("mesh2", "P2", "G2", M_2), ("mesh3", "G3", "P3", M_3),
          ("mesh4", "G4", "P4", M_4), ("mesh5", "G5", "P5", M_5), ("final", "FD1", "FD2", M_FD))
SYNCS = (("sync1", "S1", "G1", SY_1), ("sync2", "S1", "G2", SY_2), ("sync3", "S2", "P3", SY_3),
         ("sync4", "S2", "P4", SY_4), ("sync5", "S3", "P5", SY_5))
BEARINGS = (("bear_G1", "G1", "S1", BR_G1), ("bear_G2", "G2", "S1", BR_G2),
            ("bear_P3", "P3", "S2", BR_P3), ("bear_P4", "P4", "S2", BR_P4),
            ("bear_P5", "P5", "S3", BR_P5))
OTHERS = {"clutch": ("clutch_damper", ("flywheel", "hub")),
          "engine": ("engine", ("flywheel",)),
          "oil": ("oil", ()),
          "body": ("vehicle", ("car",)),
          "churn_G2": ("churning_drag", ("G2", "housing")),
          "shear_G2": ("oil_shear_drag", ("G2", "S1")),
          "tire_front": ("lugre_tire", ("front_wheels", "car")),
          "tire_rear": ("lugre_tire", ("rear_wheels", "car"))}
ARGS = ("c", "idx", "invm", "pe", "pc", "pch", "wf", "wr")


def rhs_args(arr):
    """The arrays ``rhs`` and ``dopri5`` take after their own arguments, in order."""
    return tuple(arr[k] for k in ARGS)


def build(lay):
    """Arrays of the monolithic model for a framework layout of the reference model.

    Returns a dict: ``c`` (scalar parameters, see the ``S_``/``M_``/... slots), ``idx``
    (DOF of each body, sizes and state offsets), ``invm`` (1/M per DOF), ``pe``, ``pc``,
    ``pch`` (packed parameters of engine, clutch damper and churning drag, read by the
    blocks' helpers), ``wf``, ``wr`` (load shares of the tyre patch elements), and ``n``
    (number of states). Raises ValueError if the layout is not the one ``rhs`` assumes.
    """
    kb = {k.name: k for k in lay.kernels}
    p = lay.p

    def fail(msg):
        raise ValueError(f"monolithic_reference: layout not supported: {msg}")

    def packed(name):
        k = kb[name]
        return p[k.p_off:k.p_off + k.p_len].copy()

    def check(name, typ, bodies):
        if name not in kb:
            fail(f"no block {name!r}")
        k = kb[name]
        if k.spec.cls.name != typ:
            fail(f"{name} is a {k.spec.cls.name}, expected {typ}")
        got = tuple(lay.bodies[i] for i in k.ports)
        if got != tuple(bodies):
            fail(f"{name} connects {got}, expected {tuple(bodies)}")

    def constant(name, j):
        """Constant value of signal input j of a block (wired inputs are not supported)."""
        k = kb[name]
        for ui, v in k.constants:
            if ui == k.u_off + j:
                return float(v)
        fail(f"input {j} of {name} is wired, expected a constant")

    def wired(name, j, src, out):
        k = kb[name]
        s = kb[src]
        if (k.u_off + j, s.y_off + out) not in k.wires:
            fail(f"input {j} of {name} is not wired to output {out} of {src}")

    expected = {n for n, *_ in SPRINGS + MESHES + BEARINGS} | set(OTHERS)
    expected |= {n for n, *_ in SYNCS if n in kb}
    if set(kb) != expected:
        fail(f"blocks {sorted(set(kb) ^ expected)} differ")
    if lay.body_dof[lay.body_index["housing"]] != -1 or len(lay.bodies) != len(BODIES) + 1:
        fail("expected the 21 bodies and a fixed housing")
    nd = lay.ndof
    idx = np.zeros(N_IDX, dtype=np.int64)
    for i, b in enumerate(BODIES):
        j = lay.body_index[b]
        if lay.body_dof[j] < 0 or lay.body_ratio[j] != 1.0:
            fail(f"body {b} is fixed or not at ratio 1 to its DOF")
        idx[i] = lay.body_dof[j]
    c = np.full(N_C, np.nan)
    for name, a, b, o in SPRINGS:
        check(name, "spring_damper", (a, b))
        c[o:o + 2] = packed(name)[:2]
    for name, a, b, o in MESHES:
        check(name, "gear_mesh", (a, b))
        q = packed(name)
        # R_a, R_b, k, c, b/2, law, and R_a (1 - one_way): the torque arm on a
        c[o:o + 7] = [q[0], q[1], q[2], q[3], 0.5 * q[4], q[5], (1.0 - q[6]) * q[0]]
    for name, hub, gear, o in SYNCS:
        if name in kb:
            check(name, "synchronizer", (hub, gear))
            q = packed(name)
            if q[0] > 0.5:
                fail(f"{name} is engaged in spline mode")
            c[o] = q[3] + q[4] * constant(name, 0)
        else:  # engaged and rigid: hub and gear are one DOF, no torque between them
            if idx[BODIES.index(hub)] != idx[BODIES.index(gear)]:
                fail(f"{name} has no kernel but {hub} and {gear} are not merged")
            c[o] = 0.0
    check("clutch", "clutch_damper", ("flywheel", "hub"))
    pc = packed("clutch")
    if int(pc[P_MODEL]) != 0 or kb["clutch"].x_len != 1:
        fail("clutch hysteresis is not elastoplastic")
    check("engine", "engine", ("flywheel",))
    pe = packed("engine")
    c[C_THROTTLE] = constant("engine", 0)
    check("oil", "oil", ())
    c[C_OIL] = constant("oil", 0)
    c[C_OIL + 1:C_OIL + 6] = packed("oil")
    check("body", "vehicle", ("car",))
    C_D, A, rho_a, L_a, L_b, H, grade, g, tau_pitch, m_own, m_dof = packed("body")
    m = m_dof if math.isnan(m_own) else m_own  # its own mass, else its DOF's translational
    c[C_VEH:C_VEH + 9] = [0.5 * rho_a * C_D * A, m * g * math.sin(grade), m, g, grade, L_a,
                          L_b, H, tau_pitch]
    for name, gear, shaft, o in BEARINGS:
        check(name, "bearing_drag", (gear, shaft))
        wired(name, 0, "oil", 0)
        c[o:o + 3] = packed(name)
    check("churn_G2", "churning_drag", ("G2", "housing"))
    wired("churn_G2", 0, "oil", 0)
    wired("churn_G2", 1, "oil", 1)
    pch = packed("churn_G2")
    check("shear_G2", "oil_shear_drag", ("G2", "S1"))
    wired("shear_G2", 0, "oil", 2)
    c[C_SH_G2] = packed("shear_G2")[0]
    weights = []
    for name, load, o, ix_off, ix_n in (("tire_front", 0, T_FRONT, I_XTF, I_NTF),
                                        ("tire_rear", 1, T_REAR, I_XTR, I_NTR)):
        check(name, "lugre_tire", OTHERS[name][1])
        wired(name, 0, "body", load)
        q = packed(name)
        n = int(q[14])
        if q[0] < 0.5 or q[15] > 0.5 or kb[name].x_len != n:
            fail(f"{name} is not a distributed patch with the upwind2 scheme")
        # r, sigma0, sigma1, sigma2, mu_c, mu_s, v_s, lambda, N / L, f_rr, omega_eps
        c[o:o + 11] = [q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], n / q[9], q[12],
                       q[13]]
        idx[ix_off] = kb[name].x_off
        idx[ix_n] = n
        weights.append(q[N_HEAD:N_HEAD + n].copy())
    idx[I_ND] = nd
    idx[I_XCL] = kb["clutch"].x_off
    idx[I_XVF] = kb["body"].x_off
    idx[I_LED] = lay.ledger
    if lay.n_states != lay.ledger + 2 or np.isnan(c).any():
        fail("state or parameter layout")
    invm = p[lay.p_invm:lay.p_invm + nd].copy()
    return dict(c=c, idx=idx, invm=invm, pe=pe, pc=pc, pch=pch, wf=weights[0],
                wr=weights[1], n=lay.n_states)


# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def lugre_patch(y, dy, off, n, vr, wr, C0, inv_h, sigma0, sigma1, w):
    """Distributed LuGre patch, n finite volumes, second-order upwind flux (the tyre
    block's scheme upwind2): writes dz_j/dt and returns sum_j w_j (sigma0 z_j + sigma1
    dz_j/dt). The bristles enter at the front for omega r >= 0, at the back otherwise.
    Multiplies by inv_h = N / L where the block divides by h = L / N (rounding level)."""
    ca = abs(wr)
    mu = 0.0
    z1 = 0.0
    flux_in = 0.0
    for k in range(n):
        j = k if wr >= 0.0 else n - 1 - k
        z = y[off + j]
        if k == 0:
            flux_out = 2.0 * ca * z  # linear profile through z = 0 at the entry edge
        else:
            flux_out = ca * (1.5 * z - 0.5 * z1)
        zdot = vr - C0 * z - (flux_out - flux_in) * inv_h
        dy[off + j] = zdot
        mu += w[j] * (sigma0 * z + sigma1 * zdot)
        flux_in = flux_out
        z1 = z
    return mu


@njit(cache=True, error_model="numpy", _nrt=False)
def rhs(t, y, dy, c, idx, invm, pe, pc, pch, wf, wr):
    """dy = f(t, y) of the reference car, in the framework's state layout (ledger: 0)."""
    nd = idx[I_ND]
    # ---- body angles and speeds (every ratio is 1; the housing is fixed)
    d = idx[B_FW]
    th_fw, om_fw = y[d], y[nd + d]
    d = idx[B_HUB]
    th_hub, om_hub = y[d], y[nd + d]
    d = idx[B_P1]
    th_P1, om_P1 = y[d], y[nd + d]
    d = idx[B_P0]
    th_P0, om_P0 = y[d], y[nd + d]
    d = idx[B_P2]
    th_P2, om_P2 = y[d], y[nd + d]
    d = idx[B_S2]
    th_S2, om_S2 = y[d], y[nd + d]
    d = idx[B_S3]
    th_S3, om_S3 = y[d], y[nd + d]
    d = idx[B_P3]
    th_P3, om_P3 = y[d], y[nd + d]
    d = idx[B_P4]
    th_P4, om_P4 = y[d], y[nd + d]
    d = idx[B_P5]
    th_P5, om_P5 = y[d], y[nd + d]
    d = idx[B_FD1]
    th_FD1, om_FD1 = y[d], y[nd + d]
    d = idx[B_S1]
    th_S1, om_S1 = y[d], y[nd + d]
    d = idx[B_G3]
    th_G3, om_G3 = y[d], y[nd + d]
    d = idx[B_G4]
    th_G4, om_G4 = y[d], y[nd + d]
    d = idx[B_G5]
    th_G5, om_G5 = y[d], y[nd + d]
    d = idx[B_G1]
    th_G1, om_G1 = y[d], y[nd + d]
    d = idx[B_G2]
    th_G2, om_G2 = y[d], y[nd + d]
    d = idx[B_FD2]
    th_FD2, om_FD2 = y[d], y[nd + d]
    d = idx[B_WF]
    th_wf, om_wf = y[d], y[nd + d]
    om_wr = y[nd + idx[B_WR]]
    v = y[nd + idx[B_CAR]]

    # ---- engine on the flywheel
    T_m, T_p = engine_torque(t, th_fw, om_fw, c[C_THROTTLE], pe)
    tau_fw = T_m + T_p

    # ---- clutch damper flywheel -> hub: multi-stage spring, elasto-plastic hysteresis
    xcl = idx[I_XCL]
    phi = th_fw - th_hub
    phid = om_fw - om_hub
    Ts, V, Th, stage, pen = characteristic(phi, pc)
    Tc = 0.0
    if pen != 0.0:
        lim = (pc[P_KRIGHT] if pen > 0.0 else pc[P_KLEFT]) * abs(pen)
        Tc = min(max(pc[P_CSTOP] * phid, -lim), lim)
    kh = pc[P_KH]
    z = y[xcl]
    z_ss = Th / kh
    al = elastoplastic_alpha(z, phid, z_ss, pc[P_BETA])
    dy[xcl] = phid * (1.0 - al * z / z_ss * (1.0 if phid > 0.0 else -1.0))
    T = Ts + kh * z + Tc
    tau_fw -= T
    tau_hub = T

    # ---- input shaft sections hub - P1 - P0 - P2 - S2 - S3
    T = c[S_IN0] * (th_hub - th_P1) + c[S_IN0 + 1] * (om_hub - om_P1)
    tau_hub -= T
    tau_P1 = T
    T = c[S_IN1] * (th_P1 - th_P0) + c[S_IN1 + 1] * (om_P1 - om_P0)
    tau_P1 -= T
    tau_P0 = T
    T = c[S_IN2] * (th_P0 - th_P2) + c[S_IN2 + 1] * (om_P0 - om_P2)
    tau_P0 -= T
    tau_P2 = T
    T = c[S_IN3] * (th_P2 - th_S2) + c[S_IN3 + 1] * (om_P2 - om_S2)
    tau_P2 -= T
    tau_S2 = T
    T = c[S_IN4] * (th_S2 - th_S3) + c[S_IN4 + 1] * (om_S2 - om_S3)
    tau_S2 -= T
    tau_S3 = T

    # ---- output shaft sections FD1 - S1 - G3 - G4 - G5
    T = c[S_OUT0] * (th_FD1 - th_S1) + c[S_OUT0 + 1] * (om_FD1 - om_S1)
    tau_FD1 = -T
    tau_S1 = T
    T = c[S_OUT1] * (th_S1 - th_G3) + c[S_OUT1 + 1] * (om_S1 - om_G3)
    tau_S1 -= T
    tau_G3 = T
    T = c[S_OUT2] * (th_G3 - th_G4) + c[S_OUT2 + 1] * (om_G3 - om_G4)
    tau_G3 -= T
    tau_G4 = T
    T = c[S_OUT3] * (th_G4 - th_G5) + c[S_OUT3 + 1] * (om_G4 - om_G5)
    tau_G4 -= T
    tau_G5 = T

    # ---- gear meshes: X = R_a theta_a - R_b theta_b, -F R_a on a, +F R_b on b
    o = M_1  # 1st: P1 - G1
    F, Fc = mesh_force(c[o] * th_P1 - c[o + 1] * th_G1, c[o] * om_P1 - c[o + 1] * om_G1,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_P1 -= F * c[o + 6]
    tau_G1 = F * c[o + 1]
    o = M_2  # 2nd: P2 - G2
    F, Fc = mesh_force(c[o] * th_P2 - c[o + 1] * th_G2, c[o] * om_P2 - c[o + 1] * om_G2,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_P2 -= F * c[o + 6]
    tau_G2 = F * c[o + 1]
    o = M_3  # 3rd: G3 - P3
    F, Fc = mesh_force(c[o] * th_G3 - c[o + 1] * th_P3, c[o] * om_G3 - c[o + 1] * om_P3,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_G3 -= F * c[o + 6]
    tau_P3 = F * c[o + 1]
    o = M_4  # 4th: G4 - P4
    F, Fc = mesh_force(c[o] * th_G4 - c[o + 1] * th_P4, c[o] * om_G4 - c[o + 1] * om_P4,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_G4 -= F * c[o + 6]
    tau_P4 = F * c[o + 1]
    o = M_5  # 5th: G5 - P5
    F, Fc = mesh_force(c[o] * th_G5 - c[o + 1] * th_P5, c[o] * om_G5 - c[o + 1] * om_P5,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_G5 -= F * c[o + 6]
    tau_P5 = F * c[o + 1]
    o = M_FD  # final drive: FD1 - FD2
    F, Fc = mesh_force(c[o] * th_FD1 - c[o + 1] * th_FD2, c[o] * om_FD1 - c[o + 1] * om_FD2,
                       c[o + 4], c[o + 2], c[o + 3], int(c[o + 5]))
    tau_FD1 -= F * c[o + 6]
    tau_FD2 = F * c[o + 1]

    # ---- half shafts FD2 - front wheels
    T = c[S_HALF] * (th_FD2 - th_wf) + c[S_HALF + 1] * (om_FD2 - om_wf)
    tau_FD2 -= T
    tau_wf = T

    # ---- synchronisers: open-state drag c (omega_hub - omega_gear), +T on the gear
    # (the engaged one has c = 0: its hub and gear are one DOF)
    T = c[SY_1] * (om_S1 - om_G1)
    tau_S1 -= T
    tau_G1 += T
    T = c[SY_2] * (om_S1 - om_G2)
    tau_S1 -= T
    tau_G2 += T
    T = c[SY_3] * (om_S2 - om_P3)
    tau_S2 -= T
    tau_P3 += T
    T = c[SY_4] * (om_S2 - om_P4)
    tau_S2 -= T
    tau_P4 += T
    T = c[SY_5] * (om_S3 - om_P5)
    tau_S3 -= T
    tau_P5 += T

    # ---- oil: viscosity and density at the sump temperature
    T_oil = c[C_OIL]
    nu = walther_viscosity(T_oil, c[C_OIL + 1], c[C_OIL + 2])
    rho = oil_density(T_oil, c[C_OIL + 3], c[C_OIL + 4], c[C_OIL + 5])
    eta = rho * nu

    # ---- needle bearings of the idle gears (Palmgren): -T on the gear, +T on the shaft
    o = BR_G1
    w = om_G1 - om_S1
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, c[o], c[o + 1]) * math.tanh(w / c[o + 2])
    tau_G1 -= T
    tau_S1 += T
    o = BR_G2
    w = om_G2 - om_S1
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, c[o], c[o + 1]) * math.tanh(w / c[o + 2])
    tau_G2 -= T
    tau_S1 += T
    o = BR_P3
    w = om_P3 - om_S2
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, c[o], c[o + 1]) * math.tanh(w / c[o + 2])
    tau_P3 -= T
    tau_S2 += T
    o = BR_P4
    w = om_P4 - om_S2
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, c[o], c[o + 1]) * math.tanh(w / c[o + 2])
    tau_P4 -= T
    tau_S2 += T
    o = BR_P5
    w = om_P5 - om_S3
    T = palmgren_magnitude(nu * abs(w) * RPM_PER_RAD_S, c[o], c[o + 1]) * math.tanh(w / c[o + 2])
    tau_P5 -= T
    tau_S3 += T

    # ---- 2nd gear wheel: oil film on S1 (Petroff) and churning in the sump (housing)
    w = om_G2 - om_S1
    T = eta * c[C_SH_G2] * w
    tau_G2 -= T
    tau_S1 += T
    w = om_G2  # the housing is fixed
    aw = abs(w)
    eps = pch[6]
    if aw >= eps and aw > 0.0:
        T, s_turb = churning_magnitude(aw, nu, rho, pch)
        if w < 0.0:
            T = -T
    elif eps > 0.0:
        T, s_turb = churning_magnitude(eps, nu, rho, pch)
        T = T * w / eps
    else:
        T = 0.0
    tau_G2 -= T

    # ---- vehicle body: aero drag, grade, lagged axle loads
    o = C_VEH
    F_w = c[o] * v * abs(v)
    tau_car = -(F_w + c[o + 1])
    xvf = idx[I_XVF]
    a_est = (v - y[xvf]) / c[o + 8]
    dy[xvf] = a_est
    F_zf, F_zr = axle_loads(c[o + 2], c[o + 3], c[o + 4], a_est, c[o + 5], c[o + 6], c[o + 7])

    # ---- tyres (LuGre, distributed patch): +F_x on the car, -F_x r - M on the wheel
    o = T_FRONT
    r = c[o]
    wr_ = om_wf * r
    vr = wr_ - v
    Fn = max(F_zf, 0.0)
    C0 = c[o + 1] * abs(vr) / stribeck(vr, c[o + 4], c[o + 5], c[o + 6], c[o + 7])
    mu = lugre_patch(y, dy, idx[I_XTF], idx[I_NTF], vr, wr_, C0, c[o + 8], c[o + 1], c[o + 2],
                     wf) + c[o + 3] * vr
    Fx = Fn * mu
    tau_wf -= Fx * r + rolling_moment(c[o + 9], Fn, r, om_wf, c[o + 10])
    tau_car += Fx
    o = T_REAR
    r = c[o]
    wr_ = om_wr * r
    vr = wr_ - v
    Fn = max(F_zr, 0.0)
    C0 = c[o + 1] * abs(vr) / stribeck(vr, c[o + 4], c[o + 5], c[o + 6], c[o + 7])
    mu = lugre_patch(y, dy, idx[I_XTR], idx[I_NTR], vr, wr_, C0, c[o + 8], c[o + 1], c[o + 2],
                     wr) + c[o + 3] * vr
    Fx = Fn * mu
    tau_wr = -(Fx * r + rolling_moment(c[o + 9], Fn, r, om_wr, c[o + 10]))
    tau_car += Fx

    # ---- equations of motion: qdot = v, M vdot = sum of the torques on the DOF's bodies
    for i in range(nd):
        dy[i] = y[nd + i]
        dy[nd + i] = 0.0
    dy[nd + idx[B_FW]] += tau_fw
    dy[nd + idx[B_HUB]] += tau_hub
    dy[nd + idx[B_P1]] += tau_P1
    dy[nd + idx[B_P0]] += tau_P0
    dy[nd + idx[B_P2]] += tau_P2
    dy[nd + idx[B_S2]] += tau_S2
    dy[nd + idx[B_S3]] += tau_S3
    dy[nd + idx[B_P3]] += tau_P3
    dy[nd + idx[B_P4]] += tau_P4
    dy[nd + idx[B_P5]] += tau_P5
    dy[nd + idx[B_FD1]] += tau_FD1
    dy[nd + idx[B_S1]] += tau_S1
    dy[nd + idx[B_G3]] += tau_G3
    dy[nd + idx[B_G4]] += tau_G4
    dy[nd + idx[B_G5]] += tau_G5
    dy[nd + idx[B_G1]] += tau_G1
    dy[nd + idx[B_G2]] += tau_G2
    dy[nd + idx[B_FD2]] += tau_FD2
    dy[nd + idx[B_WF]] += tau_wf
    dy[nd + idx[B_WR]] += tau_wr
    dy[nd + idx[B_CAR]] += tau_car
    for i in range(nd):
        dy[nd + i] *= invm[i]
    led = idx[I_LED]
    dy[led] = 0.0  # the energy ledger is not part of the physics
    dy[led + 1] = 0.0


# ---------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def dopri5(y, t0, t1, h0, hmax, rtol, atol, rel, safety, facmin, facmax, beta,
           c, idx, invm, pe, pc, pch, wf, wr):
    """Integrate y from t0 to t1 in place with DOPRI5 (FSAL); returns (steps, rejected,
    rhs evaluations).

    Error test and step control as the framework's loop (``core/solvers/loop.py``):
    sc_i = atol_i + rtol rel_i max(|y_i|, |ynew_i|), err = sqrt(sum (yerr_i / sc_i)^2 /
    n_ctrl), n_ctrl = number of finite atol_i (atol_i = inf: outside the norm). Accepted:
    h *= clip(safety err^-(0.2 - 0.75 beta) err_old^beta, facmin, facmax), no growth right
    after a rejection, err_old = max(err, 1e-4) (initially 1e-4). Rejected: h *= min(1,
    max(facmin, safety err^-(0.2 - 0.75 beta))). h <= hmax; the last step ends on t1. Stops
    early (t < t1) if h falls below 1e-14 max(1, |t1|) or a state becomes non-finite.
    """
    n = y.size
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    yn = np.empty(n)
    n_ctrl = 0
    for i in range(n):
        if math.isfinite(atol[i]):
            n_ctrl += 1
    n_ctrl = max(n_ctrl, 1)
    expo = 0.2 - 0.75 * beta
    t_eps = 1e-12 * max(1.0, abs(t1))
    hmin = 1e-14 * max(1.0, abs(t1))
    t = t0
    h = h0
    err_old = 1e-4
    last_rejected = False
    rhs(t, y, k1, c, idx, invm, pe, pc, pch, wf, wr)
    steps = 0
    rejected = 0
    nfev = 1
    while t < t1 - t_eps:
        if h > hmax:
            h = hmax
        if t + h > t1:
            h = t1 - t
        for i in range(n):
            yt[i] = y[i] + h * 0.2 * k1[i]
        rhs(t + 0.2 * h, yt, k2, c, idx, invm, pe, pc, pch, wf, wr)
        for i in range(n):
            yt[i] = y[i] + h * (3.0 / 40.0 * k1[i] + 9.0 / 40.0 * k2[i])
        rhs(t + 0.3 * h, yt, k3, c, idx, invm, pe, pc, pch, wf, wr)
        for i in range(n):
            yt[i] = y[i] + h * (44.0 / 45.0 * k1[i] - 56.0 / 15.0 * k2[i] + 32.0 / 9.0 * k3[i])
        rhs(t + 0.8 * h, yt, k4, c, idx, invm, pe, pc, pch, wf, wr)
        for i in range(n):
            yt[i] = y[i] + h * (19372.0 / 6561.0 * k1[i] - 25360.0 / 2187.0 * k2[i]
                                + 64448.0 / 6561.0 * k3[i] - 212.0 / 729.0 * k4[i])
        rhs(t + 8.0 / 9.0 * h, yt, k5, c, idx, invm, pe, pc, pch, wf, wr)
        for i in range(n):
            yt[i] = y[i] + h * (9017.0 / 3168.0 * k1[i] - 355.0 / 33.0 * k2[i]
                                + 46732.0 / 5247.0 * k3[i] + 49.0 / 176.0 * k4[i]
                                - 5103.0 / 18656.0 * k5[i])
        rhs(t + h, yt, k6, c, idx, invm, pe, pc, pch, wf, wr)
        for i in range(n):
            yn[i] = y[i] + h * (35.0 / 384.0 * k1[i] + 500.0 / 1113.0 * k3[i]
                                + 125.0 / 192.0 * k4[i] - 2187.0 / 6784.0 * k5[i]
                                + 11.0 / 84.0 * k6[i])
        rhs(t + h, yn, k7, c, idx, invm, pe, pc, pch, wf, wr)
        nfev += 6
        err = 0.0
        for i in range(n):
            e = h * (71.0 / 57600.0 * k1[i] - 71.0 / 16695.0 * k3[i] + 71.0 / 1920.0 * k4[i]
                     - 17253.0 / 339200.0 * k5[i] + 22.0 / 525.0 * k6[i] - 1.0 / 40.0 * k7[i])
            sc = atol[i] + rtol * rel[i] * max(abs(y[i]), abs(yn[i]))
            q = e / sc
            err += q * q
        err = math.sqrt(err / n_ctrl)
        if not (err <= 1.0):  # also NaN
            rejected += 1
            fac = max(facmin, safety * err ** -expo) if math.isfinite(err) else facmin
            h *= min(fac, 1.0)
            last_rejected = True
            if h < hmin:
                break
            continue
        finite = True
        for i in range(n):
            if not math.isfinite(yn[i]):
                finite = False
        if not finite:
            break
        steps += 1
        t += h
        for i in range(n):
            y[i] = yn[i]
        k1, k7 = k7, k1  # FSAL: f(t + h, ynew) is the next step's first stage
        if err == 0.0:
            fac = facmax
        else:
            fac = min(facmax, max(facmin, safety * err ** -expo * err_old ** beta))
        if last_rejected and fac > 1.0:
            fac = 1.0
        err_old = max(err, 1e-4)
        h *= fac
        last_rejected = False
    return steps, rejected, nfev


# ---------------------------------------------------------------------------------------
# timing and checks (run as a script)

def _mono_loop():
    @njit(error_model="numpy")
    def loop(nrep, t, y, dy, c, idx, invm, pe, pc, pch, wf, wr):
        acc = 0.0
        for i in range(nrep):
            rhs(t + i * 1e-12, y, dy, c, idx, invm, pe, pc, pch, wf, wr)
            acc += dy[idx[I_ND]]
        return acc
    return loop


def _framework_loop(f):
    """A loop calling the generated rhs ``f`` directly (inlined: no call through a pointer)."""
    from rattle.core.abi import address

    @njit(error_model="numpy")
    def loop(nrep, t, s, p, ds, W, ix, probe):
        acc = 0.0
        for i in range(nrep):
            f(t + i * 1e-12, address(s), address(p), address(ds), address(W), address(ix))
            acc += ds[probe]
        return acc
    return loop


def rhs_time_ns(loop, args, nrep=200_000, repeat=5):
    """Best of ``repeat`` runs of ``loop(nrep, *args)``, in ns per call (compiles first)."""
    loop(10, *args)
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        loop(nrep, *args)
        best = min(best, time.perf_counter() - t0)
    return best / nrep * 1e9


def groups(lay):
    """(name, slice) of the state groups: angles, speeds, each block's internal states."""
    out = [("angles", slice(0, lay.ndof)), ("speeds", slice(lay.ndof, 2 * lay.ndof))]
    out += [(kb.name, slice(kb.x_off, kb.x_off + kb.x_len)) for kb in lay.kernels if kb.x_len]
    return out


def compare(lay, mod, arr, states, t=0.0):
    """Worst difference of the derivatives over ``states``: per group max |diff| divided by
    the max |ds| of the framework in that group. Returns (worst, per-group dict)."""
    from rattle.core.abi import array_functions
    from rattle.core.system import initial_work

    p = lay.p.copy()
    W = initial_work(lay)
    ds = np.zeros(lay.n_states)
    dm = np.zeros(lay.n_states)
    args = rhs_args(arr)
    per = {}
    for y in states:
        array_functions(mod)[0](t, y, p, ds, W, lay.ix)
        rhs(t, y, dm, *args)
        for name, sl in groups(lay):
            scale = np.max(np.abs(ds[sl]))
            diff = np.max(np.abs(ds[sl] - dm[sl]))
            rel = diff / scale if scale > 0 else diff
            per[name] = max(per.get(name, 0.0), rel)
    return max(per.values()), per


def perturbed(lay, y0, rng, n, angle):
    """n states around y0: angles +- angle rad, speeds +- 1 rad/s, internal states a little."""
    out = []
    nd = lay.ndof
    for _ in range(n):
        y = y0.copy()
        y[:nd] += angle * rng.standard_normal(nd)
        y[nd:2 * nd] += rng.standard_normal(nd)
        for kb in lay.kernels:
            for j, st in enumerate(kb.states):
                y[kb.x_off + j] += 0.3 * st.scale * rng.standard_normal()
        out.append(y)
    return out


def main():
    from rattle.core.model import load_model
    from rattle.core.run import prepare, simulate
    from rattle.core.system import initial_state, initial_work, max_step, tolerances
    from rattle.models import builtin

    model = load_model(builtin("reference"))
    lay, mod = prepare(model)
    arr = build(lay)
    args = rhs_args(arr)
    y0 = initial_state(lay)
    nd = lay.ndof

    # ---- derivatives against the framework's rhs
    rng = np.random.default_rng(1)
    print("derivatives, max |diff| / max |ds| per state group (worst group):")
    worst, per = compare(lay, mod, arr, [y0])
    print(f"  initial state:                     {worst:.2e}")
    w1, per1 = compare(lay, mod, arr, perturbed(lay, y0, rng, 20, 1e-4), t=0.01)
    print(f"  20 states, angles +-1e-4 rad:      {w1:.2e}")
    w2, per2 = compare(lay, mod, arr, perturbed(lay, y0, rng, 20, 3e-3), t=0.02)
    print(f"  20 states, angles +-3e-3 (contact): {w2:.2e}")
    for name in per2:
        print(f"      {name:<12} {max(per1[name], per2[name]):.2e}")

    # ---- rhs per call
    p = lay.p.copy()
    W = initial_work(lay)
    ds = np.zeros(lay.n_states)
    ym = y0.copy()
    t_mono = rhs_time_ns(_mono_loop(), (0.0, ym, np.zeros(lay.n_states), *args))
    t_fw = rhs_time_ns(_framework_loop(mod.rhs), (0.0, y0.copy(), p, ds, W, lay.ix, nd))
    print(f"rhs per call (200k calls, best of 5): monolithic {t_mono:.0f} ns, framework "
          f"{t_fw:.0f} ns, ratio {t_fw / t_mono:.2f}")

    # ---- 0.3 s launch: monolithic dopri5 vs the framework's run
    t_end = 0.3
    sv = model.solver
    atol, rel = tolerances(lay, sv)
    hmax = min(max_step(lay, sv)[0], t_end)
    h0 = min(hmax, 1e-5 * max(1.0, t_end), 1.0 / model.scenario["sample_rate"])  # as simulate
    y = y0.copy()
    dopri5(y, 0.0, 1e-6, h0, hmax, sv["rtol"], atol, rel, 0.9, 0.2, 5.0, 0.0, *args)
    best = math.inf
    for _ in range(3):
        y = y0.copy()
        t0 = time.perf_counter()
        steps, rej, nfev = dopri5(y, 0.0, t_end, h0, hmax, sv["rtol"], atol, rel, 0.9, 0.2,
                                  5.0, 0.0, *args)
        best = min(best, time.perf_counter() - t0)
    res = simulate(model, t_end=t_end)
    res = simulate(model, t_end=t_end)  # warm: the first one may compile
    st = res.stats
    yf = res.final_state
    print(f"0.3 s launch, rtol {sv['rtol']:g}, hmax {hmax:.3g} s:")
    print(f"  monolithic: {steps} steps, {rej} rejected, {nfev} rhs, {best:.3f} s "
          f"({best / nfev * 1e9:.0f} ns per rhs incl. the step)")
    print(f"  framework:  {st['steps']} steps, {st['rejected']} rejected, "
          f"{st['rhs_evaluations']} rhs, solve {st['solve_time']:.3f} s (with events and "
          f"10 kHz output); framework / monolithic = {st['solve_time'] / best:.2f}")
    print("  final speeds          monolithic        framework")
    for name in ("flywheel", "hub", "S1", "G2", "P3", "front_wheels", "car"):
        i = nd + lay.body_dof[lay.body_index[name]]
        print(f"  {lay.state_names[i]:<20} {y[i]:16.10f} {yf[i]:16.10f}")
    phys = slice(0, lay.ledger)
    print(f"  max |diff| of the physical final states: {np.max(np.abs(y[phys] - yf[phys])):.3e}"
          f" (speeds {np.max(np.abs(y[nd:2 * nd] - yf[nd:2 * nd])):.3e} rad/s)")
    # derivatives on the trajectory's end state too (contacts, slipping tyres)
    wt, _ = compare(lay, mod, arr, [y, yf], t=t_end)
    print(f"  derivatives at the two final states: {wt:.2e}")


if __name__ == "__main__":
    main()
