"""A monolithic hand-written numba DOPRI5 for the benchmark chain of bench_core.py.

The same equations as the framework's generated system (spring-dampers, gear meshes with
the no_pull law, constant and tabulated torques), written as one flat right-hand side
with the parameters in a few arrays, and the same DOPRI5 step, error norm (per-state
absolute scales, PI control) and step cap, but no contact-event location and no outputs: what a careful
engineer would write by hand for this one model. It measures the framework's overhead.
"""
import math

import numpy as np
from numba import njit

from rattle.blocks.mesh import mesh_force
from rattle.blocks.sources import interp_table


def build(lay):
    """Arrays of the monolithic system for a layout of the benchmark chain."""
    m = lay.model
    b = lay.body_index
    springs = np.array([[b[s.connect["a"]], b[s.connect["b"]], s.values["k"], s.values["c"]]
                        for s in m.blocks.values() if s.cls.name == "spring_damper"])
    meshes = np.array([[b[s.connect["a"]], b[s.connect["b"]], s.values["base_radius_a"],
                        s.values["base_radius_b"], s.values["k"], s.values["c"],
                        0.5 * s.values["backlash"]]
                       for s in m.blocks.values() if s.cls.name == "gear_mesh"])
    consts = np.array([[b[s.connect["flange"]], s.values["torque"]] for s in m.blocks.values()
                       if s.cls.name == "torque_source" and s.values["mode"] == "constant"])
    eng = m.blocks["engine"]
    tab = np.concatenate([[len(eng.values["_x"])], eng.values["_x"], eng.values["_y"]])
    return dict(springs=springs, meshes=meshes, consts=consts, tab=tab,
                eng=b[eng.connect["flange"]], ratio=np.array(lay.body_ratio),
                dof=np.array(lay.body_dof, dtype=np.int64),
                invm=lay.p[lay.p_invm:lay.p_invm + lay.ndof].copy(), nd=lay.ndof,
                nb=len(lay.bodies))


@njit(cache=True, error_model="numpy")
def rhs(t, y, dy, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd):
    nb = theta.size
    for i in range(dy.size):
        dy[i] = 0.0  # internal and ledger states of the framework's layout stay constant
    for i in range(nb):
        theta[i] = ratio[i] * y[dof[i]]
        omega[i] = ratio[i] * y[nd + dof[i]]
        tau[i] = 0.0
    for s in range(springs.shape[0]):
        a = int(springs[s, 0])
        c = int(springs[s, 1])
        T = springs[s, 2] * (theta[a] - theta[c]) + springs[s, 3] * (omega[a] - omega[c])
        tau[a] -= T
        tau[c] += T
    for s in range(meshes.shape[0]):
        a = int(meshes[s, 0])
        c = int(meshes[s, 1])
        Ra = meshes[s, 2]
        Rb = meshes[s, 3]
        F, Fc = mesh_force(Ra * theta[a] - Rb * theta[c], Ra * omega[a] - Rb * omega[c],
                           meshes[s, 6], meshes[s, 4], meshes[s, 5], 1)
        tau[a] -= F * Ra
        tau[c] += F * Rb
    for s in range(consts.shape[0]):
        tau[int(consts[s, 0])] += consts[s, 1]
    tau[eng] += interp_table(t, tab, 1, int(tab[0]))
    for d in range(nd):
        dy[d] = y[nd + d]
    for i in range(nb):
        dy[nd + dof[i]] += ratio[i] * tau[i] * invm[dof[i]]


def ivp_rhs(arr, n):
    """f(t, y) for scipy's solve_ivp: the same rhs, jitted, returning a new array."""
    springs, meshes, consts, tab = arr["springs"], arr["meshes"], arr["consts"], arr["tab"]
    eng, ratio, dof, invm, nd, nb = (arr[k] for k in ("eng", "ratio", "dof", "invm", "nd", "nb"))

    @njit(error_model="numpy")
    def f(t, y):
        dy = np.empty(n)
        rhs(t, y, dy, np.empty(nb), np.empty(nb), np.empty(nb), springs, meshes, consts, tab,
            eng, ratio, dof, invm, nd)
        return dy

    return f


@njit(cache=True, error_model="numpy")
def dopri5(y, t0, t1, h, hmax, rtol, atol, rel, springs, meshes, consts, tab, eng, ratio, dof,
           invm, nd, nb, beta=0.04):
    """Integrate in place with rattle's error test (states with atol = inf outside the
    norm) and PI step control; returns (steps, rejected, rhs evaluations)."""
    n = y.size
    n_ctrl = 0
    for i in range(n):
        if math.isfinite(atol[i]):
            n_ctrl += 1
    expo = 0.2 - 0.75 * beta
    errold = 1e-4
    last_rejected = False
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    yn = np.empty(n)
    theta = np.empty(nb)
    omega = np.empty(nb)
    tau = np.empty(nb)
    t = t0
    rhs(t, y, k1, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
    steps = rejected = 0
    nfev = 1
    while t < t1 - 1e-12:
        h = min(h, hmax, t1 - t)
        for i in range(n):
            yt[i] = y[i] + h * 0.2 * k1[i]
        rhs(t + 0.2 * h, yt, k2, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        for i in range(n):
            yt[i] = y[i] + h * (3 / 40 * k1[i] + 9 / 40 * k2[i])
        rhs(t + 0.3 * h, yt, k3, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        for i in range(n):
            yt[i] = y[i] + h * (44 / 45 * k1[i] - 56 / 15 * k2[i] + 32 / 9 * k3[i])
        rhs(t + 0.8 * h, yt, k4, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        for i in range(n):
            yt[i] = y[i] + h * (19372 / 6561 * k1[i] - 25360 / 2187 * k2[i]
                                + 64448 / 6561 * k3[i] - 212 / 729 * k4[i])
        rhs(t + 8 / 9 * h, yt, k5, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        for i in range(n):
            yt[i] = y[i] + h * (9017 / 3168 * k1[i] - 355 / 33 * k2[i] + 46732 / 5247 * k3[i]
                                + 49 / 176 * k4[i] - 5103 / 18656 * k5[i])
        rhs(t + h, yt, k6, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        for i in range(n):
            yn[i] = y[i] + h * (35 / 384 * k1[i] + 500 / 1113 * k3[i] + 125 / 192 * k4[i]
                                - 2187 / 6784 * k5[i] + 11 / 84 * k6[i])
        rhs(t + h, yn, k7, theta, omega, tau, springs, meshes, consts, tab, eng, ratio, dof, invm, nd)
        nfev += 6
        err = 0.0
        for i in range(n):
            e = h * (71 / 57600 * k1[i] - 71 / 16695 * k3[i] + 71 / 1920 * k4[i]
                     - 17253 / 339200 * k5[i] + 22 / 525 * k6[i] - 1 / 40 * k7[i])
            sc = atol[i] + rtol * rel[i] * max(abs(y[i]), abs(yn[i]))
            err += (e / sc) ** 2
        err = math.sqrt(err / n_ctrl)
        if err <= 1.0:
            t += h
            for i in range(n):
                y[i] = yn[i]
                k1[i] = k7[i]
            steps += 1
            fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** -expo
                                                         * errold ** beta))
            if last_rejected:
                fac = min(fac, 1.0)
            errold = max(err, 1e-4)
            h *= fac
            last_rejected = False
        else:
            rejected += 1
            h *= min(1.0, max(0.2, 0.9 * err ** -expo)) if err == err else 0.2
            last_rejected = True
            if h < 1e-14:
                break
    return steps, rejected, nfev
