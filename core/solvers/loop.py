"""The compiled integration loop: steps, error control, dense sampling and contact events.

A template: :mod:`rattle.core.loops` puts it after a stepper and the index table's header
(``IX_*``, see ``ixtable.py``) into one module per stepper, compiled once for every model.
It needs the stepper's ``stepper_step``, ``stepper_dense_prep``, ``stepper_dense``,
``ADAPTIVE``, ``NSTAGE_EVALS``, ``LAST``. The model's compiled ``rhs`` and ``clearances``
arrive as first-class function arguments (a call through a pointer), so that no model's
code is compiled into the loop.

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

Contact events. For each clearance element (X, Xdot, half gap H) the region is +1 (X >= H),
-1 (X <= -H) or 0 (gap). A change of region within a step is located on the dense output
(Illinois method, |X - H| to ``cfg[CFG_XTOL]`` times H). An entry into contact is an impact
only when the element is *armed*: after the last contact on that flank, X went at least
``delta`` (``cfg[CFG_CHATTER]`` times the backlash) back into the gap. This stops a gear that
rests on a flank under numerical noise from producing a storm of events.
"""
import math

import numpy as np
from numba import njit

# ctx (float64 array)
CTX_T, CTX_H, CTX_TEND, CTX_TSAMPLE0, CTX_DT, CTX_HMAX, CTX_HMIN, CTX_RTOL = 0, 1, 2, 3, 4, 5, 6, 7
CTX_ERROLD, CTX_NCTRL, CTX_STEP_BUDGET = 8, 9, 10
NCTX = 11
# istat (int64 array)
ST_STEPS, ST_REJECTED, ST_RHS, ST_EVENTS, ST_NSAMP, ST_NEV, ST_SAMPLE_K, ST_FAIL_STATE = (
    0, 1, 2, 3, 4, 5, 6, 7)
ST_LOCATE, ST_CROSSINGS = 8, 9
NSTAT = 10
# cfg (float64 array)
CFG_SAFETY, CFG_FACMIN, CFG_FACMAX, CFG_CHATTER, CFG_XTOL, CFG_BETA, CFG_PEAKS = 0, 1, 2, 3, 4, 5, 6
NCFG = 7
# work arrays: wk (NWK x n) rows, wc (NWC x max(ncl, 1)) rows
WK_YTMP, WK_YNEW, WK_YERR, WK_DTMP, WK_SUB_TMP, WK_SUB_NEW, WK_SUB_ERR = 0, 1, 2, 3, 4, 5, 6
WK_WORST = 7  # per state: the tried steps whose error it dominated (Python resets it)
NWK = 8
# K holds 2 NK rows: the step's stages, then those of the sub-step to an impact
WC_XN, WC_VN, WC_HN, WC_XC, WC_VC, WC_HC = 0, 1, 2, 3, 4, 5
NWC = 6
# per-clearance state cl (float64, NCL x 6): region, armed_pos, armed_neg, t_last, X_last, V_last
# per-clearance stats cls (float64, NCL x 4): impacts_pos, impacts_neg, t_contact_pos, t_contact_neg

STATUS_BUFFER = 0
STATUS_DONE = 1
STATUS_EVENTS_FULL = 2
STATUS_YIELD = 3  # ctx[CTX_STEP_BUDGET] steps done: Python checks the progress, then goes on
STATUS_STEP_TOO_SMALL = -1
STATUS_NONFINITE = -2
STATUS_KERNEL_ERROR = -3  # a block kernel raised; istat[ST_FAIL_STATE] is its number


@njit(cache=True, error_model="numpy", _nrt=False)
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
        clearances(t + s * h, ytmp, p, W, ix, Xc, Vc, Hc)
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
def init_clearances(clearances, t, y, p, W, ix, cl, cfg, wc):
    """Regions and arming of every clearance element at the initial state."""
    Xc = wc[WC_XC]
    Vc = wc[WC_VC]
    Hc = wc[WC_HC]
    clearances(t, y, p, W, ix, Xc, Vc, Hc)
    for i in range(ix[IX_NCL]):
        H = Hc[i]
        delta = cfg[CFG_CHATTER] * 2.0 * H
        cl[i, 0] = _region(Xc[i], H)
        cl[i, 1] = 1.0 if Xc[i] < H - delta else 0.0
        cl[i, 2] = 1.0 if Xc[i] > -H + delta else 0.0
        cl[i, 3] = t
        cl[i, 4] = Xc[i]
        cl[i, 5] = Vc[i]


@njit(cache=True, error_model="numpy", _nrt=False)
def _close_contact(i, region, t_event, cl, cls):
    """Book the time spent in the region that ends at t_event."""
    if region > 0.0:
        cls[i, 2] += t_event - cl[i, 3]
    elif region < 0.0:
        cls[i, 3] += t_event - cl[i, 3]
    cl[i, 3] = t_event


@njit(cache=True, error_model="numpy", _nrt=False)
def _cross(i, flank, t_ev, v_ev, cl, cls, istat, ev_t, ev_pair, ev_flank, ev_v):
    """Element i crosses the boundary of ``flank`` (+1 / -1) at t_ev: entry or exit."""
    entering = cl[i, 0] != flank
    istat[ST_CROSSINGS] += 1  # every change of contact state, entries and exits
    _close_contact(i, cl[i, 0], t_ev, cl, cls)
    if not entering:
        cl[i, 0] = 0.0
        return
    cl[i, 0] = flank
    armed_col = 1 if flank > 0.0 else 2
    if cl[i, armed_col] > 0.0:
        cl[i, armed_col] = 0.0
        n = istat[ST_NEV]
        ev_t[n] = t_ev
        ev_pair[n] = i
        ev_flank[n] = int(flank)
        ev_v[n] = v_ev
        istat[ST_NEV] = n + 1
        istat[ST_EVENTS] += 1
        if flank > 0.0:
            cls[i, 0] += 1.0
        else:
            cls[i, 1] += 1.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _kernel_failed(W, w_err, istat):
    """Did a kernel raise (the rhs left its number in W[w_err])? Then name it in istat."""
    if W[w_err] == 0.0:
        return False
    istat[ST_FAIL_STATE] = int(W[w_err]) - 1
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _impact_velocity(rhs, clearances, i, flank, s, t, h, y, K, p, W, ix, wk, Xc, Vc, Hc, cl,
                     istat, v_dense):
    """Xdot at an entry located at t + s h that will count as an impact: from a step of the
    method from t to the impact, not from the dense output (whose error in the middle of a
    long free flight was 2e-3 of Xdot at the default tolerance); 6 rhs evaluations."""
    if cl[i, 0] == flank:
        return v_dense  # an exit
    if cl[i, 1 if flank > 0.0 else 2] <= 0.0:
        return v_dense  # not armed: no impact is recorded
    Ks = K[NK:2 * NK]
    for j in range(y.size):
        Ks[0, j] = K[0, j]  # f(t, y): the step's first stage is the sub-step's too
    stepper_step(rhs, t, y, s * h, p, W, ix, Ks, wk[WK_SUB_TMP], wk[WK_SUB_NEW],
                 wk[WK_SUB_ERR])
    istat[ST_RHS] += NSTAGE_EVALS
    clearances(t + s * h, wk[WK_SUB_NEW], p, W, ix, Xc, Vc, Hc)
    return Vc[i]


@njit(cache=True, error_model="numpy", _nrt=False)
def _events(rhs, clearances, t, h, y, ynew, K, D, dense_ready, p, W, ix, wk, ytmp, Xn, Vn, Hn,
            Xc, Vc, Hc, cl, cls, cfg, istat, ev_t, ev_pair, ev_flank, ev_v):
    """Regions of every clearance element at the end of the step; a change of region is
    located on the dense output (prepared here on first need). Returns dense_ready."""
    clearances(t + h, ynew, p, W, ix, Xn, Vn, Hn)
    xtol_f = cfg[CFG_XTOL]
    for i in range(ix[IX_NCL]):
        H = Hn[i]
        if H <= 0.0:
            continue
        r_old = cl[i, 0]
        r_new = _region(Xn[i], H)
        if r_new != r_old:
            if not dense_ready:
                stepper_dense_prep(y, ynew, h, K, D)
                dense_ready = True
            Xa = cl[i, 4]
            Xb = Xn[i]
            # crossings of +H and of -H within the step, in time order
            s_pos = -1.0
            v_pos = 0.0
            s_neg = -1.0
            v_neg = 0.0
            if (r_old == 1.0) != (r_new == 1.0):
                s_pos, v_pos = _locate(clearances, H, Xa, Xb, i, t, h, D, p, W, ix, ytmp, Xc, Vc, Hc,
                                       xtol_f * H, istat)
            if (r_old == -1.0) != (r_new == -1.0):
                s_neg, v_neg = _locate(clearances, -H, Xa, Xb, i, t, h, D, p, W, ix, ytmp, Xc, Vc, Hc,
                                       xtol_f * H, istat)
            if s_pos >= 0.0 and s_neg >= 0.0 and s_neg < s_pos:
                v = _impact_velocity(rhs, clearances, i, -1.0, s_neg, t, h, y, K, p, W, ix, wk,
                                     Xc, Vc, Hc, cl, istat, v_neg)
                _cross(i, -1.0, t + s_neg * h, v, cl, cls, istat, ev_t, ev_pair, ev_flank, ev_v)
                s_neg = -1.0
            for flank, s, v in ((1.0, s_pos, v_pos), (-1.0, s_neg, v_neg)):
                if s >= 0.0:
                    v = _impact_velocity(rhs, clearances, i, flank, s, t, h, y, K, p, W, ix,
                                         wk, Xc, Vc, Hc, cl, istat, v)
                    _cross(i, flank, t + s * h, v, cl, cls, istat, ev_t, ev_pair, ev_flank,
                           ev_v)
            cl[i, 0] = r_new
        # arming: the gear moved back into the gap by at least delta
        delta = cfg[CFG_CHATTER] * 2.0 * H
        if Xn[i] < H - delta:
            cl[i, 1] = 1.0
        if Xn[i] > -H + delta:
            cl[i, 2] = 1.0
        cl[i, 4] = Xn[i]
        cl[i, 5] = Vn[i]
    return dense_ready


@njit(cache=True, error_model="numpy", _nrt=False, nogil=True)
def advance(rhs, clearances, ctx, istat, cfg, y, K, p, W, ix, atol, rel, wk, wc, D,
            out_t, out_y, out_sig, rec_idx,
            ev_t, ev_pair, ev_flank, ev_v,
            cl, cls, peak_max, peak_min):
    """Integrate until the end time or until the output buffers are nearly full.

    Returns a status: 1 done, 0 sample buffer full, 2 event buffer full, -1 step size too
    small, -2 non-finite state (``istat[ST_FAIL_STATE]`` names the state).
    """
    n = y.size
    nbuf = out_t.size
    nevbuf = ev_t.size
    ncl = ix[IX_NCL]
    ytmp = wk[WK_YTMP]
    ynew = wk[WK_YNEW]
    yerr = wk[WK_YERR]
    dtmp = wk[WK_DTMP]
    worst_count = wk[WK_WORST]
    Xn = wc[WC_XN]
    Vn = wc[WC_VN]
    Hn = wc[WC_HN]
    Xc = wc[WC_XC]
    Vc = wc[WC_VC]
    Hc = wc[WC_HC]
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
        rhs(t, y, p, dtmp, W, ix)
        m = istat[ST_NSAMP]
        out_t[m] = t
        for i in range(n):
            out_y[m, i] = y[i]
        for j in range(nrec):
            out_sig[m, j] = W[rec_idx[j]]
        istat[ST_NSAMP] = m + 1
        istat[ST_SAMPLE_K] += 1
        t_next = ctx[CTX_TSAMPLE0] + istat[ST_SAMPLE_K] * dt

    last_rejected = False
    budget = int(ctx[CTX_STEP_BUDGET])  # absolute: Python moves it on at each yield
    while True:
        if t >= t_end - t_eps:
            status = STATUS_DONE
            break
        if istat[ST_STEPS] + istat[ST_REJECTED] >= budget:
            status = STATUS_YIELD
            break
        room = nbuf - istat[ST_NSAMP]
        if room < int(min(h, hmax) / dt) + 2:
            status = STATUS_BUFFER
            break
        if nevbuf - istat[ST_NEV] < 2 * ncl + 1:
            status = STATUS_EVENTS_FULL
            break
        if h > hmax:
            h = hmax
        if t + h > t_end:
            h = t_end - t
        stepper_step(rhs, t, y, h, p, W, ix, K, ytmp, ynew, yerr)
        istat[ST_RHS] += NSTAGE_EVALS
        if _kernel_failed(W, w_err, istat):
            status = STATUS_KERNEL_ERROR
            break
        err = 0.0
        iworst = 0
        if ADAPTIVE:
            worst = 0.0
            for i in range(n):
                sc = atol[i] + rtol * rel[i] * max(abs(y[i]), abs(ynew[i]))
                q = yerr[i] / sc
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
        total = 0.0
        for i in range(n):
            total += ynew[i]
        if not math.isfinite(total):  # a nan or inf anywhere makes the sum non-finite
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
                                  wk, ytmp, Xn, Vn, Hn, Xc, Vc, Hc, cl, cls, cfg, istat, ev_t,
                                  ev_pair, ev_flank, ev_v)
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
            rhs(t_next, ytmp, p, dtmp, W, ix)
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
            if err == 0.0:
                fac = facmax
            else:
                fac = safety * err ** -expo * ctx[CTX_ERROLD] ** beta
                fac = min(facmax, max(facmin, fac))
            if last_rejected and fac > 1.0:
                fac = 1.0
            ctx[CTX_ERROLD] = max(err, 1e-4)
            h = h * fac
            last_rejected = False
    ctx[CTX_T] = t
    ctx[CTX_H] = h
    return status


@njit(cache=True, error_model="numpy", _nrt=False)
def start(rhs, t, y, p, W, ix, K):
    """First stage f(t0, y0) (later steps reuse the last stage: FSAL)."""
    rhs(t, y, p, K[0], W, ix)
