"""The compiled integration loop: steps, error control, dense sampling and contact events.

A template: :mod:`rattle.core.loops` puts it after a stepper and the index table's header
(``IX_*``, see ``ixtable.py``) into one module per stepper, compiled once for every model.
It needs the stepper's ``stepper_step``, ``stepper_error``, ``stepper_dense_prep``,
``stepper_dense``, ``ADAPTIVE``, ``NSTAGE_EVALS``, ``LAST``. The model's compiled ``rhs``
and ``clearances`` arrive as first-class function arguments (a call through a pointer), so
that no model's code is compiled into the loop.

``advance`` runs until the output buffers are nearly full, the end time is reached or the
count of tried steps (over all calls) reaches ``ctx[CTX_STEP_BUDGET]``, then returns to
Python, which writes the chunk, checks the progress, moves the budget on and advances the
progress bar: no Python per step. ``wk[WK_WORST]`` counts, per
state, the steps tried whose error that state dominated: the states that limit the step.
It allocates nothing (the caller passes every work array) and is compiled without numba's
reference counting and without the GIL, so a writer thread can store the previous chunk
while the next one is integrated.

Error control (Hairer & Wanner's DOPRI5). With ``sc_i = atol_i + rtol * rel_i *
max(|y_i|, |y_new_i|)`` the step is accepted when the RMS of ``err_i / sc_i`` over the
controlled states (``ctx[CTX_NCTRL]`` of them; a state with ``atol_i = inf`` is outside the
norm) is <= 1. Positions have ``rel_i = 0`` and ``atol_i = rtol * (nominal position
scale)``, so that a shaft angle of 1e3 rad is controlled as tightly as one of 1e-3 rad: what
matters is the twist and the mesh displacement. The new step is
``h_new = h * clip(safety * err^-(0.2 - 0.75 beta) * err_old^beta, facmin, facmax)``: the
PI (Lund-stabilised) controller of Hairer's code with ``beta = cfg[CFG_BETA]`` (0: the
classical I controller); after a rejection the step does not grow.

Contact records. For each clearance element (X, Xdot, half gap H) the region is +1
(X >= H), -1 (X <= -H) or 0 (gap). A change of region within a step is located on the dense
output (Illinois method, |X - H| to ``cfg[CFG_XTOL]`` times H). Every contact is recorded,
at its exit, as one row of ``ev`` (columns ``EV_*``): entry time and Xdot, exit time and
Xdot, the peak contact force, the flank; ``ev_pair`` names the element. The entry's Xdot
comes from a step of the method to the located entry (see ``_impact_velocity``), the exit's
from the dense output. The peak force is the largest |F| of the contact over the step ends
(where W holds the outputs at the accepted state; F is the element's first output, its
W index in the index table at ``ix[IX_CLF]``), refined by the vertex of the parabola
through the largest value and its two neighbours. Which entries are impacts is decided
afterwards, from the records (an impact-energy threshold, ``rattle.post.metrics``).
"""
import math

import numpy as np
from numba import njit

# ctx (float64 array)
CTX_T, CTX_H, CTX_TEND, CTX_TSAMPLE0, CTX_DT, CTX_HMAX, CTX_HMIN, CTX_RTOL = 0, 1, 2, 3, 4, 5, 6, 7
CTX_LOG_ERROLD, CTX_NCTRL, CTX_STEP_BUDGET, CTX_REJECTED = 8, 9, 10, 11
NCTX = 12
LOG_ERR_MIN = math.log(1e-4)  # the least err_old of the PI controller
# istat (int64 array)
ST_STEPS, ST_REJECTED, ST_RHS, ST_EVENTS, ST_NSAMP, ST_NEV, ST_SAMPLE_K, ST_FAIL_STATE = (
    0, 1, 2, 3, 4, 5, 6, 7)
ST_LOCATE, ST_CROSSINGS = 8, 9
NSTAT = 10
# cfg (float64 array)
CFG_SAFETY, CFG_FACMIN, CFG_FACMAX, CFG_XTOL, CFG_BETA, CFG_PEAKS = 0, 1, 2, 3, 4, 5
NCFG = 6
# work arrays: wk (NWK x n) rows, wc (NWC x max(ncl, 1)) rows
WK_YTMP, WK_YNEW, WK_DTMP, WK_SUB_TMP, WK_SUB_NEW = 0, 1, 2, 3, 4
WK_WORST = 5  # per state: the tried steps whose error it dominated (Python resets it)
NWK = 6
# K holds 2 NK rows: the step's stages, then those of the sub-step to an impact
WC_XN, WC_VN, WC_HN, WC_XC, WC_VC, WC_HC, WC_FN = 0, 1, 2, 3, 4, 5, 6
NWC = 7
# per-clearance state cl (float64, NCL x NCLC): the region, when it began, X and Xdot at the
# last step end; of the open contact: entry time and Xdot, and the step-end samples of |F|
# that give its peak (the largest, the one before it, the one after it, the last one)
CL_REGION, CL_T_REGION, CL_X, CL_V, CL_T_IN, CL_V_IN = 0, 1, 2, 3, 4, 5
CL_F_MAX, CL_T_MAX, CL_F_BEFORE, CL_T_BEFORE, CL_F_AFTER, CL_T_AFTER, CL_F_LAST, CL_T_LAST = (
    6, 7, 8, 9, 10, 11, 12, 13)
NCLC = 14
# per-clearance stats cls (float64, NCL x 2): time in contact on the drive and coast flank
# contact records ev (float64, NEV_BUF x NEVC), one row per contact, written at its exit
EV_T_IN, EV_V_IN, EV_T_OUT, EV_V_OUT, EV_F_PEAK, EV_FLANK = 0, 1, 2, 3, 4, 5
NEVC = 6

STATUS_BUFFER = 0
STATUS_DONE = 1
STATUS_EVENTS_FULL = 2
STATUS_YIELD = 3  # ctx[CTX_STEP_BUDGET] steps done: Python checks the progress, then goes on
STATUS_STEP_TOO_SMALL = -1
STATUS_NONFINITE = -2
STATUS_KERNEL_ERROR = -3  # a block kernel raised; istat[ST_FAIL_STATE] is its number


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _region(X, H):
    if X >= H:
        return 1.0
    if X <= -H:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _locate(clearances, target, Xa, Xb, i, t, h, D, p, W, ix, ytmp, Xc, Vc, Hc, xtol, istat):
    """Root of X_i(s) = target for s in [0, 1] (X_i(0) = Xa, X_i(1) = Xb), Illinois method.

    Returns s and Xdot_i at the root.
    """
    a = 0.0
    b = 1.0
    fa = Xa - target
    fb = Xb - target
    side = 0
    s = 1.0
    v = 0.0
    for _ in range(80):
        if fb == fa:
            s = 0.5 * (a + b)
        else:
            s = (a * fb - b * fa) / (fb - fa)
        stepper_dense(D, s, ytmp)
        call_clearances(clearances, t + s * h, ytmp, p, W, ix, Xc, Vc, Hc)
        istat[ST_LOCATE] += 1
        fs = Xc[i] - target
        v = Vc[i]
        if abs(fs) <= xtol or (b - a) * h <= 1e-15:
            break
        if fs * fb > 0.0:
            b = s
            fb = fs
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a = s
            fa = fs
            if side == 1:
                fb *= 0.5
            side = 1
    return s, v


@njit(cache=True, error_model="numpy", _nrt=False)
def _open_contact(i, t_in, v_in, cl):
    """A contact of element i begins at t_in with Xdot v_in (NaN: in contact at the start)."""
    cl[i, CL_T_IN] = t_in
    cl[i, CL_V_IN] = v_in
    cl[i, CL_F_MAX] = -1.0  # no step-end sample yet
    cl[i, CL_F_BEFORE] = -1.0
    cl[i, CL_F_AFTER] = -1.0
    cl[i, CL_F_LAST] = -1.0


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _sample_force(i, t, F, cl):
    """One step-end sample |F| at t of element i's open contact (see _peak_force)."""
    if F > cl[i, CL_F_MAX]:
        cl[i, CL_F_BEFORE] = cl[i, CL_F_LAST]
        cl[i, CL_T_BEFORE] = cl[i, CL_T_LAST]
        cl[i, CL_F_MAX] = F
        cl[i, CL_T_MAX] = t
        cl[i, CL_F_AFTER] = -1.0
    elif cl[i, CL_F_AFTER] < 0.0:
        cl[i, CL_F_AFTER] = F
        cl[i, CL_T_AFTER] = t
    cl[i, CL_F_LAST] = F
    cl[i, CL_T_LAST] = t


@njit(cache=True, error_model="numpy", _nrt=False)
def _peak_force(i, cl):
    """Peak |F| of element i's open contact: the largest step-end sample, raised to the vertex
    of the parabola through it and its neighbours when that vertex lies between them
    (NaN without a sample: a contact shorter than a step)."""
    f1 = cl[i, CL_F_MAX]
    if f1 < 0.0:
        return math.nan
    f0 = cl[i, CL_F_BEFORE]
    f2 = cl[i, CL_F_AFTER]
    if f0 < 0.0 or f2 < 0.0:
        return f1
    d0 = cl[i, CL_T_BEFORE] - cl[i, CL_T_MAX]
    d2 = cl[i, CL_T_AFTER] - cl[i, CL_T_MAX]
    if not (d0 < 0.0 < d2):
        return f1
    # p(t) = f1 + b (t - t1) + a (t - t1)^2 through the three samples
    a = ((f0 - f1) / d0 - (f2 - f1) / d2) / (d0 - d2)
    b = (f0 - f1) / d0 - a * d0
    if not (a < 0.0):
        return f1
    s = -b / (2.0 * a)
    if s <= d0 or s >= d2:
        return f1
    return f1 - b * b / (4.0 * a)


@njit(cache=True, error_model="numpy", _nrt=False)
def init_clearances(clearances, t, y, p, W, ix, cl, cfg, wc):
    """Regions of every clearance element at the initial state; a contact closed there is
    recorded from t with an unknown entry velocity (NaN). The contacts still closed when a
    run stops are recorded by the caller (exit time NaN), from ``cl`` and ``_peak_force``."""
    Xc = wc[WC_XC]
    Vc = wc[WC_VC]
    Hc = wc[WC_HC]
    call_clearances(clearances, t, y, p, W, ix, Xc, Vc, Hc)
    for i in range(ix[IX_NCL]):
        # an element without backlash (H = 0) has no gap: no region, no contact records
        cl[i, CL_REGION] = _region(Xc[i], Hc[i]) if Hc[i] > 0.0 else 0.0
        cl[i, CL_T_REGION] = t
        cl[i, CL_X] = Xc[i]
        cl[i, CL_V] = Vc[i]
        _open_contact(i, t, math.nan, cl)


@njit(cache=True, error_model="numpy", _nrt=False)
def _close_region(i, t_event, cl, cls):
    """Book the time spent in the region that ends at t_event."""
    region = cl[i, CL_REGION]
    if region > 0.0:
        cls[i, 0] += t_event - cl[i, CL_T_REGION]
    elif region < 0.0:
        cls[i, 1] += t_event - cl[i, CL_T_REGION]
    cl[i, CL_T_REGION] = t_event


@njit(cache=True, error_model="numpy", _nrt=False)
def _cross(i, flank, t_ev, v_ev, cl, cls, istat, ev, ev_pair):
    """Element i crosses the boundary of ``flank`` (+1 / -1) at t_ev with Xdot v_ev: an exit
    writes the contact's record, an entry opens a contact."""
    istat[ST_CROSSINGS] += 1  # every change of contact state, entries and exits
    _close_region(i, t_ev, cl, cls)
    if cl[i, CL_REGION] == flank:  # an exit
        n = istat[ST_NEV]
        ev[n, EV_T_IN] = cl[i, CL_T_IN]
        ev[n, EV_V_IN] = cl[i, CL_V_IN]
        ev[n, EV_T_OUT] = t_ev
        ev[n, EV_V_OUT] = v_ev
        ev[n, EV_F_PEAK] = _peak_force(i, cl)
        ev[n, EV_FLANK] = flank
        ev_pair[n] = i
        istat[ST_NEV] = n + 1
        istat[ST_EVENTS] += 1
        cl[i, CL_REGION] = 0.0
        return
    cl[i, CL_REGION] = flank
    _open_contact(i, t_ev, v_ev, cl)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _kernel_failed(W, w_err, istat):
    """Did a kernel raise (the rhs left its number in W[w_err])? Then name it in istat."""
    if W[w_err] == 0.0:
        return False
    istat[ST_FAIL_STATE] = int(W[w_err]) - 1
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _impact_velocity(rhs, clearances, i, flank, s, t, h, y, K, p, W, ix, wk, Xc, Vc, Hc, cl,
                     istat, v_dense):
    """Xdot at a crossing located at t + s h: for an entry from a step of the method from t
    to the entry, not from the dense output (whose error in the middle of a long free flight
    was 2e-3 of Xdot at the default tolerance); 6 rhs evaluations. An exit keeps v_dense."""
    if cl[i, CL_REGION] == flank:
        return v_dense  # an exit
    Ks = K[NK:2 * NK]
    for j in range(y.size):
        Ks[0, j] = K[0, j]  # f(t, y): the step's first stage is the sub-step's too
    stepper_step(rhs, t, y, s * h, p, W, ix, Ks, wk[WK_SUB_TMP], wk[WK_SUB_NEW])
    istat[ST_RHS] += NSTAGE_EVALS
    call_clearances(clearances, t + s * h, wk[WK_SUB_NEW], p, W, ix, Xc, Vc, Hc)
    return Vc[i]


@njit(cache=True, error_model="numpy", _nrt=False)
def _crossings(rhs, clearances, i, r_old, r_new, H, t, h, y, K, D, p, W, ix, wk, ytmp, Xa,
               Xb, Xc, Vc, Hc, cl, cls, cfg, istat, ev, ev_pair):
    """Element i left region r_old for r_new within the step (the dense output D is ready):
    locate the crossings of +H and of -H and book them in time order."""
    xtol = cfg[CFG_XTOL] * H
    s_pos = -1.0
    v_pos = 0.0
    s_neg = -1.0
    v_neg = 0.0
    if (r_old == 1.0) != (r_new == 1.0):
        s_pos, v_pos = _locate(clearances, H, Xa, Xb, i, t, h, D, p, W, ix, ytmp, Xc, Vc, Hc,
                               xtol, istat)
    if (r_old == -1.0) != (r_new == -1.0):
        s_neg, v_neg = _locate(clearances, -H, Xa, Xb, i, t, h, D, p, W, ix, ytmp, Xc, Vc, Hc,
                               xtol, istat)
    if s_pos >= 0.0 and s_neg >= 0.0 and s_neg < s_pos:
        v = _impact_velocity(rhs, clearances, i, -1.0, s_neg, t, h, y, K, p, W, ix, wk,
                             Xc, Vc, Hc, cl, istat, v_neg)
        _cross(i, -1.0, t + s_neg * h, v, cl, cls, istat, ev, ev_pair)
        s_neg = -1.0
    for flank, s, v in ((1.0, s_pos, v_pos), (-1.0, s_neg, v_neg)):
        if s >= 0.0:
            v = _impact_velocity(rhs, clearances, i, flank, s, t, h, y, K, p, W, ix,
                                 wk, Xc, Vc, Hc, cl, istat, v)
            _cross(i, flank, t + s * h, v, cl, cls, istat, ev, ev_pair)
    cl[i, CL_REGION] = r_new


# inlined into advance: the check of every step; the crossings themselves are out of line
@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _events(rhs, clearances, t, h, y, ynew, K, D, dense_ready, p, W, ix, wk, ytmp, Xn, Vn, Hn,
            Xc, Vc, Hc, cl, cls, cfg, istat, ev, ev_pair, Fn):
    """Regions of every clearance element at the end of the step; a change of region is
    located on the dense output (prepared here on first need). Returns dense_ready."""
    ncl = ix[IX_NCL]
    clf = ix[IX_CLF]
    for i in range(ncl):  # W holds the outputs at (t + h, ynew) until a sub-step below
        k = ix[clf + i]
        Fn[i] = abs(W[k]) if k >= 0 else math.nan
    call_clearances(clearances, t + h, ynew, p, W, ix, Xn, Vn, Hn)
    for i in range(ncl):
        H = Hn[i]
        if H <= 0.0:
            continue
        r_old = cl[i, CL_REGION]
        r_new = _region(Xn[i], H)
        if r_new != r_old:
            if not dense_ready:
                stepper_dense_prep(y, ynew, h, K, D)
                dense_ready = True
            _crossings(rhs, clearances, i, r_old, r_new, H, t, h, y, K, D, p, W, ix, wk,
                       ytmp, cl[i, CL_X], Xn[i], Xc, Vc, Hc, cl, cls, cfg, istat, ev, ev_pair)
        if r_new != 0.0 and Fn[i] == Fn[i]:
            _sample_force(i, t + h, Fn[i], cl)
        cl[i, CL_X] = Xn[i]
        cl[i, CL_V] = Vn[i]
    return dense_ready


@njit(cache=True, error_model="numpy", _nrt=False, nogil=True)
def advance(rhs, clearances, ctx, istat, cfg, y, K, p, W, ix, atol, rel, wk, wc, D,
            out_t, out_y, out_sig, rec_idx,
            ev, ev_pair, cl, cls, peak_max, peak_min):
    """Integrate until the end time or until the output buffers are nearly full.

    Returns a status: 1 done, 0 sample buffer full, 2 event buffer full, -1 step size too
    small, -2 non-finite state (``istat[ST_FAIL_STATE]`` names the state).
    """
    n = y.size
    nbuf = out_t.size
    nevbuf = ev.shape[0]
    ncl = ix[IX_NCL]
    ytmp = wk[WK_YTMP]
    ynew = wk[WK_YNEW]
    dtmp = wk[WK_DTMP]
    worst_count = wk[WK_WORST]
    Xn = wc[WC_XN]
    Vn = wc[WC_VN]
    Hn = wc[WC_HN]
    Xc = wc[WC_XC]
    Vc = wc[WC_VC]
    Hc = wc[WC_HC]
    Fn = wc[WC_FN]
    nrec = rec_idx.size
    y_off = ix[IX_W_Y]
    n_y = ix[IX_NY] if cfg[CFG_PEAKS] > 0.0 else 0
    w_err = ix[IX_W_ERR]

    t = ctx[CTX_T]
    h = ctx[CTX_H]
    t_end = ctx[CTX_TEND]
    dt = ctx[CTX_DT]
    hmax = ctx[CTX_HMAX]
    hmin = ctx[CTX_HMIN]
    rtol = ctx[CTX_RTOL]
    n_ctrl = ctx[CTX_NCTRL]
    safety = cfg[CFG_SAFETY]
    facmin = cfg[CFG_FACMIN]
    facmax = cfg[CFG_FACMAX]
    beta = cfg[CFG_BETA]
    expo = 0.2 - 0.75 * beta
    status = STATUS_DONE
    t_eps = 1e-12 * max(1.0, abs(t_end))

    # a sample due at the current time (the first one) is the state itself
    t_next = ctx[CTX_TSAMPLE0] + istat[ST_SAMPLE_K] * dt
    while t_next <= t + t_eps and t_next <= t_end + t_eps and istat[ST_NSAMP] < nbuf:
        call_rhs(rhs, t, y, p, dtmp, W, ix)
        m = istat[ST_NSAMP]
        out_t[m] = t
        for i in range(n):
            out_y[m, i] = y[i]
        for j in range(nrec):
            out_sig[m, j] = W[rec_idx[j]]
        istat[ST_NSAMP] = m + 1
        istat[ST_SAMPLE_K] += 1
        t_next = ctx[CTX_TSAMPLE0] + istat[ST_SAMPLE_K] * dt

    last_rejected = ctx[CTX_REJECTED] != 0.0  # kept over a return to Python
    budget = int(ctx[CTX_STEP_BUDGET])  # absolute: Python moves it on at each yield
    while True:
        if t >= t_end - t_eps:
            status = STATUS_DONE
            break
        if istat[ST_STEPS] + istat[ST_REJECTED] >= budget:
            status = STATUS_YIELD
            break
        # room for the samples of the next step: int(min(h, hmax) / dt) + 2 of them, tested
        # without the division
        if min(h, hmax) >= (nbuf - istat[ST_NSAMP] - 1) * dt:
            status = STATUS_BUFFER
            break
        if nevbuf - istat[ST_NEV] < 2 * ncl + 1:
            status = STATUS_EVENTS_FULL
            break
        if h > hmax:
            h = hmax
        if t + h > t_end:
            h = t_end - t
        stepper_step(rhs, t, y, h, p, W, ix, K, ytmp, ynew)
        istat[ST_RHS] += NSTAGE_EVALS
        if _kernel_failed(W, w_err, istat):
            status = STATUS_KERNEL_ERROR
            break
        err = 0.0
        iworst = 0
        total = 0.0  # of ynew: a nan or inf anywhere makes it non-finite
        if ADAPTIVE:
            # one pass over the states: the error estimate, its norm and the sum
            worst = 0.0
            for i in range(n):
                total += ynew[i]
                sc = atol[i] + rtol * rel[i] * max(abs(y[i]), abs(ynew[i]))
                q = stepper_error(h, K, i) / sc
                q2 = q * q
                err += q2
                if not (q2 <= worst):  # also catches NaN
                    worst = q2
                    iworst = i
            err = math.sqrt(err / n_ctrl)
            worst_count[iworst] += 1.0
            if not (err <= 1.0):
                istat[ST_REJECTED] += 1
                if math.isfinite(err):
                    fac = max(facmin, safety * err ** -expo)
                else:
                    fac = facmin
                h = h * min(fac, 1.0)
                last_rejected = True
                if h < hmin:
                    istat[ST_FAIL_STATE] = iworst
                    status = STATUS_STEP_TOO_SMALL
                    break
                continue
        else:
            for i in range(n):
                total += ynew[i]
        if not math.isfinite(total):
            for i in range(n):
                if not math.isfinite(ynew[i]):
                    istat[ST_FAIL_STATE] = i
                    break
            status = STATUS_NONFINITE
            break
        istat[ST_STEPS] += 1
        # W now holds the outputs at (t + h, ynew): the last stage was evaluated there
        for j in range(n_y):
            v = W[y_off + j]
            if v > peak_max[j]:
                peak_max[j] = v
            if v < peak_min[j]:
                peak_min[j] = v
        # the dense output is prepared only for a step that needs it (an event or a sample)
        dense_ready = False
        if ncl > 0:
            dense_ready = _events(rhs, clearances, t, h, y, ynew, K, D, dense_ready, p, W, ix,
                                  wk, ytmp, Xn, Vn, Hn, Xc, Vc, Hc, cl, cls, cfg, istat, ev,
                                  ev_pair, Fn)
            if _kernel_failed(W, w_err, istat):
                status = STATUS_KERNEL_ERROR
                break
        # samples inside (t, t + h]
        t_next = ctx[CTX_TSAMPLE0] + istat[ST_SAMPLE_K] * dt
        while t_next <= t + h + t_eps and t_next <= t_end + t_eps and istat[ST_NSAMP] < nbuf:
            if not dense_ready:
                stepper_dense_prep(y, ynew, h, K, D)
                dense_ready = True
            s = (t_next - t) / h
            if s > 1.0:
                s = 1.0
            stepper_dense(D, s, ytmp)
            call_rhs(rhs, t_next, ytmp, p, dtmp, W, ix)
            if W[w_err] != 0.0:
                break
            m = istat[ST_NSAMP]
            out_t[m] = t_next
            for i in range(n):
                out_y[m, i] = ytmp[i]
            for j in range(nrec):
                out_sig[m, j] = W[rec_idx[j]]
            istat[ST_NSAMP] = m + 1
            istat[ST_SAMPLE_K] += 1
            t_next = ctx[CTX_TSAMPLE0] + istat[ST_SAMPLE_K] * dt
        if _kernel_failed(W, w_err, istat):  # in a sample's rhs
            status = STATUS_KERNEL_ERROR
            break
        t = t + h
        for i in range(n):
            y[i] = ynew[i]
            K[0, i] = K[LAST, i]
        if ADAPTIVE:
            # safety err^-expo err_old^beta, with logarithms: one log and one exp per step
            # instead of two pows
            if err == 0.0:
                fac = facmax
                log_err = LOG_ERR_MIN
            else:
                log_err = math.log(err)
                fac = safety * math.exp(beta * ctx[CTX_LOG_ERROLD] - expo * log_err)
                fac = min(facmax, max(facmin, fac))
            if last_rejected and fac > 1.0:
                fac = 1.0
            ctx[CTX_LOG_ERROLD] = max(log_err, LOG_ERR_MIN)  # err_old >= 1e-4 (Hairer's)
            h = h * fac
            last_rejected = False
    ctx[CTX_T] = t
    ctx[CTX_H] = h
    ctx[CTX_REJECTED] = 1.0 if last_rejected else 0.0
    return status


@njit(cache=True, error_model="numpy", _nrt=False)
def start(rhs, t, y, p, W, ix, K):
    """First stage f(t0, y0) (later steps reuse the last stage: FSAL)."""
    call_rhs(rhs, t, y, p, K[0], W, ix)
