/* The reference car by hand in C: the yardstick of rattle's speed (issue 23, item 1).
 *
 * rc_rhs       dy = f(t, y) of models/reference.yaml, one function per element law, ported
 *              by hand from the blocks' numba helpers (blocks/NAME.py); the torques on each
 *              body are summed in the order of rattle's kernels, so that the derivatives
 *              agree with rattle's generated rhs to the last bit where libm agrees.
 * rc_solve     the loop of core/solvers/loop.py with the stepper of core/solvers/dopri5.py:
 *              DOPRI5 (FSAL), the same error norm and PI controller, Hairer's dense output,
 *              samples every dt on the dense output, and the contacts of the six gear
 *              meshes: a change of region (+1 drive flank, 0 gap, -1 coast flank) within a
 *              step is located on the dense output by the Illinois method, the entry's Xdot
 *              comes from a sub-step of the method to the entry, every contact is recorded
 *              at its exit (entry and exit time and Xdot, peak force, flank).
 *              Not done (rattle's bookkeeping): the energy ledger (its two states stay 0),
 *              the outputs of every block, their true peaks, the per-state count of the
 *              steps each state limited, the chunked return to Python.
 *
 * Build: cc -O2 -march=native -ffp-contract=off -fPIC -shared reference.c -o ... -lm
 * (-ffp-contract=off: no fused multiply-add, as numba compiles; the benchmark also times
 * the default contraction.)
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "reference.h"

#define PI 3.14159265358979323846
#define RPM_PER_RAD_S (30.0 / PI)
#define PALMGREN_LIMIT 2e-3 /* nu n at the branch change of Palmgren's law (m^2/s rpm) */

static inline double maxd(double a, double b) { return b > a ? b : a; } /* Python's max */
static inline double mind(double a, double b) { return b < a ? b : a; }

/* ---------------------------------------------------------------------------------------
 * engine (blocks/engine.py): T_m = throttle T_full(omega), T_p = sum_k A_k(omega)
 * cos(order_k theta + phi_k); packed: head E_*, orders, phases, amplitudes, amplitude
 * table (M speeds, N columns of M), full-load table (K speeds, K torques)
 */
enum { E_MODE, E_TORQUE, E_PHASING, E_OMEGA_P, E_FIRINGS, E_HLOAD, E_N, E_M, E_K, E_HEAD };

/* the interval [lo, lo + 1] of the sorted x = p[s..s+n) that holds xq (bisection; xq
 * strictly inside the table) */
static int interval(double xq, const double *p, int s, int n)
{
    int lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (p[s + mid] <= xq)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* y(x) of the table x = p[s..s+n), y = p[s+n..s+2n), linear, held beyond the ends */
static double interp_table(double xq, const double *p, int s, int n)
{
    if (xq <= p[s])
        return p[s + n];
    if (xq >= p[s + n - 1])
        return p[s + 2 * n - 1];
    int lo = interval(xq, p, s, n), hi = lo + 1;
    double x0 = p[s + lo], x1 = p[s + hi], y0 = p[s + n + lo], y1 = p[s + n + hi];
    return y0 + (y1 - y0) * (xq - x0) / (x1 - x0);
}

/* interval lo and weight w of x in the table x = p[s..s+n): y = y_lo + w (y_lo+1 - y_lo) */
static void bracket(double xq, const double *p, int s, int n, int *lo_out, double *w_out)
{
    if (xq <= p[s]) {
        *lo_out = 0;
        *w_out = 0.0;
        return;
    }
    if (xq >= p[s + n - 1]) {
        *lo_out = n - 2;
        *w_out = 1.0;
        return;
    }
    int lo = interval(xq, p, s, n), hi = lo + 1;
    double x0 = p[s + lo];
    *lo_out = lo;
    *w_out = (xq - x0) / (p[s + hi] - x0);
}

/* engine torque T_m + T_p on the flywheel (seed eq. 1-3, crank-angle or time phasing) */
static double engine_torque(double t, double theta, double omega, double throttle,
                            const double *p)
{
    int N = (int)p[E_N], M = (int)p[E_M], K = (int)p[E_K];
    int o_ord = E_HEAD, o_phi = o_ord + N, o_amp = o_phi + N, o_tab = o_amp + N;
    int o_full = o_tab + M + N * M;
    double T_full = (int)p[E_MODE] == 0 ? p[E_TORQUE] : interp_table(omega, p, o_full, K);
    throttle = mind(maxd(throttle, 0.0), 1.0);
    double T_m = throttle * T_full;
    double scale = (int)p[E_HLOAD] == 1 ? throttle : 1.0;
    int lo = 0;
    double w = 0.0;
    if (M > 0)
        bracket(omega, p, o_tab, M, &lo, &w);
    int time_form = (int)p[E_PHASING] == 1;
    double T_p = 0.0;
    for (int k = 0; k < N; k++) {
        double A;
        if (M > 0) {
            int c0 = o_tab + M + k * M;
            A = p[c0 + lo] + w * (p[c0 + lo + 1] - p[c0 + lo]);
        } else {
            A = p[o_amp + k];
        }
        double arg = time_form ? (p[o_ord + k] / p[E_FIRINGS]) * p[E_OMEGA_P] * t
                               : p[o_ord + k] * theta;
        T_p += scale * A * cos(arg + p[o_phi + k]);
    }
    return T_m + T_p;
}

/* ---------------------------------------------------------------------------------------
 * clutch damper (blocks/damper.py): piecewise-linear spring over nodes x_0 < .. < x_m,
 * hysteresis level T_h per segment, end stops beyond; packed: head P_*, x, T, V, hL, hR
 */
enum { P_MODEL, P_EPS, P_KH, P_BETA, P_KLEFT, P_KRIGHT, P_CSTOP, P_N, P_IZERO, P_HEAD };

/* spring torque, hysteresis level and end-stop penetration at the relative angle phi:
 * in segment j, s = (phi - x_j) / (x_j+1 - x_j): T = T_j + (T_j+1 - T_j) s,
 * T_h = hL_j + (hR_j - hL_j) s; beyond an end node (d = phi - x_end): T = T_end + k_stop d,
 * T_h held, penetration d. (The spring energy and the stage are outputs: not computed.) */
static void damper_characteristic(double phi, const double *p, double *T, double *Th,
                                  double *pen)
{
    int n = (int)p[P_N];
    int ox = P_HEAD, oT = P_HEAD + n, oL = P_HEAD + 3 * n, oR = P_HEAD + 4 * n - 1;
    if (phi >= p[ox + n - 1]) {
        double d = phi - p[ox + n - 1];
        *T = p[oT + n - 1] + p[P_KRIGHT] * d;
        *Th = p[oR + n - 2];
        *pen = d;
        return;
    }
    if (phi <= p[ox]) {
        double d = phi - p[ox];
        *T = p[oT] + p[P_KLEFT] * d;
        *Th = p[oL];
        *pen = d;
        return;
    }
    int lo = interval(phi, p, ox, n);
    if (phi < 0.0 && phi == p[ox + lo])
        lo -= 1; /* a coast knee belongs to the outer stage */
    double s = (phi - p[ox + lo]) / (p[ox + lo + 1] - p[ox + lo]);
    double T0 = p[oT + lo];
    *T = T0 + (p[oT + lo + 1] - T0) * s;
    *Th = p[oL + lo] + (p[oR + lo] - p[oL + lo]) * s;
    *pen = 0.0;
}

/* alpha(z, phidot) of the elasto-plastic friction (Dupont et al. 2002): 0 while unloading
 * or |z| <= z_ba = beta z_ss, 1 for |z| >= z_ss, a half sine between */
static double elastoplastic_alpha(double z, double phidot, double z_ss, double beta)
{
    if (z * phidot <= 0.0)
        return 0.0;
    double az = fabs(z), z_ba = beta * z_ss;
    if (az <= z_ba)
        return 0.0;
    if (az >= z_ss)
        return 1.0;
    return 0.5 * (1.0 + sin(PI * (az - 0.5 * (z_ba + z_ss)) / (z_ss - z_ba)));
}

/* ---------------------------------------------------------------------------------------
 * gear mesh (blocks/mesh.py): X = R_a theta_a - R_b theta_b, dead zone f(X) of half gap
 * b/2, law seed F = k f + c Xdot (in contact), no_pull (F = 0 where it would pull),
 * elasto_backlash (|F_d| <= |F_c|); -F R_a on a, +F R_b on b
 */
enum { LAW_SEED, LAW_NO_PULL, LAW_ELASTO_BACKLASH };

static double mesh_force(double X, double Xd, double half, double k, double c, int law)
{
    double f = X >= half ? X - half : (X <= -half ? X + half : 0.0);
    if (f == 0.0)
        return 0.0;
    double Fc = k * f, Fd = c * Xd;
    if (law == LAW_SEED)
        return Fc + Fd;
    if (law == LAW_NO_PULL) {
        double F = Fc + Fd;
        return F * f < 0.0 ? 0.0 : F;
    }
    if (f > 0.0)
        return Fc + Fd <= 0.0 ? 0.0 : Fc + mind(Fc, Fd);
    return Fc + Fd >= 0.0 ? 0.0 : Fc + maxd(Fc, Fd);
}

/* the mesh at slot o between bodies a and b: adds its torques */
static inline void mesh(const double *c, int o, double th_a, double om_a, double th_b,
                        double om_b, double *tau_a, double *tau_b)
{
    double F = mesh_force(c[o] * th_a - c[o + 1] * th_b, c[o] * om_a - c[o + 1] * om_b,
                          c[o + 4], c[o + 2], c[o + 3], (int)c[o + 5]);
    *tau_a -= F * c[o + 6];
    *tau_b += F * c[o + 1];
}

/* ---------------------------------------------------------------------------------------
 * shaft section (blocks/springs.py): T = k (theta_a - theta_b) + c (omega_a - omega_b),
 * -T on a, +T on b; open synchroniser (blocks/synchro.py): T = c (omega_hub - omega_gear),
 * -T on the hub, +T on the gear
 */
static inline void shaft(const double *c, int o, double th_a, double om_a, double th_b,
                         double om_b, double *tau_a, double *tau_b)
{
    double T = c[o] * (th_a - th_b) + c[o + 1] * (om_a - om_b);
    *tau_a -= T;
    *tau_b += T;
}

static inline void synchroniser(double c_open, double om_hub, double om_gear,
                                double *tau_hub, double *tau_gear)
{
    double T = c_open * (om_hub - om_gear);
    *tau_hub -= T;
    *tau_gear += T;
}

/* ---------------------------------------------------------------------------------------
 * oil (blocks/oil.py): Walther nu_cSt = 10^(10^(A - B log10 T)) - 0.7, rho = rho_ref /
 * (1 + expansion (T - T_ref)); drags (blocks/drag.py)
 */
static inline double walther_viscosity(double T, double A, double B)
{
    return (pow(10.0, pow(10.0, A - B * log10(T))) - 0.7) * 1e-6;
}

static inline double oil_density(double T, double rho_ref, double T_ref, double expansion)
{
    return rho_ref / (1.0 + expansion * (T - T_ref));
}

/* needle bearing (Palmgren): |T| = c_high (nu n)^(2/3) above nu n = 2e-3, T_low below;
 * T = |T| tanh(w / w_eps) with w = omega_gear - omega_shaft: -T on the gear, +T on the shaft */
static inline void bearing(const double *c, int o, double nu, double om_gear, double om_shaft,
                           double *tau_gear, double *tau_shaft)
{
    double w = om_gear - om_shaft;
    double nu_n = nu * fabs(w) * RPM_PER_RAD_S;
    double mag = nu_n >= PALMGREN_LIMIT ? c[o] * pow(nu_n, 2.0 / 3.0) : c[o + 1];
    double T = mag * tanh(w / c[o + 2]);
    *tau_gear -= T;
    *tau_shaft += T;
}

/* churning (Changenet & Velex 2007) at |omega| = aw > 0: (1 - s) rho G_lam nu^0.21 aw^0.59
 * + s rho G_turb aw^0.24, s: weight of the turbulent regime by the regime number N = aw L_N
 * / nu (0 below N_lam, 1 above N_turb, logarithmic between); packed G_lam, G_turb, L_N,
 * regime (0 auto, 1 laminar, 2 turbulent), N_lam, N_turb, omega_eps */
static double churning_magnitude(double aw, double nu, double rho, const double *p)
{
    int regime = (int)p[3];
    double s;
    if (regime == 1) {
        s = 0.0;
    } else if (regime == 2) {
        s = 1.0;
    } else {
        double N = aw * p[2] / nu;
        if (N <= p[4])
            s = 0.0;
        else if (N >= p[5])
            s = 1.0;
        else
            s = log(N / p[4]) / log(p[5] / p[4]);
    }
    double T = 0.0;
    if (s < 1.0)
        T += (1.0 - s) * rho * p[0] * pow(nu, 0.21) * pow(aw, 0.59);
    if (s > 0.0)
        T += s * rho * p[1] * pow(aw, 0.24);
    return T;
}

/* churning torque at omega (the housing is fixed), linear through 0 below omega_eps */
static double churning(double w, double nu, double rho, const double *p)
{
    double aw = fabs(w), eps = p[6];
    if (aw >= eps && aw > 0.0) {
        double T = churning_magnitude(aw, nu, rho, p);
        return w > 0.0 ? T : -T;
    }
    if (eps > 0.0)
        return churning_magnitude(eps, nu, rho, p) * w / eps;
    return 0.0;
}

/* ---------------------------------------------------------------------------------------
 * vehicle (blocks/vehicle.py) and LuGre tyre, distributed patch (blocks/tire.py)
 */

/* axle loads from the moment balance: F_zf = (L_b m g cos - m (a + g sin) H) / (L_a + L_b),
 * F_zr = (L_a m g cos + m (a + g sin) H) / (L_a + L_b) */
static void axle_loads(double m, double g, double grade, double a, double L_a, double L_b,
                       double H, double *F_zf, double *F_zr)
{
    double wheelbase = L_a + L_b;
    double along = m * (a + g * sin(grade)) * H;
    double normal = m * g * cos(grade);
    *F_zf = (L_b * normal - along) / wheelbase;
    *F_zr = (L_a * normal + along) / wheelbase;
}

/* Stribeck curve g(v_r) = mu_c + (mu_s - mu_c) exp(-|v_r / v_s|^lambda) */
static inline double stribeck(double vr, double mu_c, double mu_s, double v_s, double lam)
{
    return mu_c + (mu_s - mu_c) * exp(-pow(fabs(vr / v_s), lam));
}

/* the patch of n finite volumes, second-order upwind flux: dz_j/dt = v_r - C0 z_j -
 * (flux_out - flux_in) N / L, flux = |omega r| z reconstructed upwind (2 z at the entry
 * edge, where z = 0); bristles enter at the front for omega r >= 0. Writes dz/dt and
 * returns sum_j w_j (sigma0 z_j + sigma1 dz_j/dt). */
static double lugre_patch(const double *z, double *dz, int n, double vr, double wr, double C0,
                          double inv_h, double sigma0, double sigma1, const double *w)
{
    double ca = fabs(wr), mu = 0.0, z1 = 0.0, flux_in = 0.0;
    for (int k = 0; k < n; k++) {
        int j = wr >= 0.0 ? k : n - 1 - k;
        double zj = z[j];
        double flux_out = k == 0 ? 2.0 * ca * zj : ca * (1.5 * zj - 0.5 * z1);
        double zdot = vr - C0 * zj - (flux_out - flux_in) * inv_h;
        dz[j] = zdot;
        mu += w[j] * (sigma0 * zj + sigma1 * zdot);
        flux_in = flux_out;
        z1 = zj;
    }
    return mu;
}

/* tyre at slot o on the wheel (omega) and the car (v), normal load F_z: F_x = F_n mu,
 * mu = patch + sigma2 v_r; +F_x on the car, -(F_x r + M) on the wheel, M = f_rr F_n r
 * tanh(omega / omega_eps) */
static void tyre(const double *c, int o, const double *z, double *dz, int n, const double *w,
                 double om, double v, double F_z, double *tau_wheel, double *tau_car)
{
    double r = c[o], sigma0 = c[o + 1];
    double wr = om * r;
    double vr = wr - v;
    double Fn = maxd(F_z, 0.0);
    double C0 = sigma0 * fabs(vr) / stribeck(vr, c[o + 4], c[o + 5], c[o + 6], c[o + 7]);
    double mu = lugre_patch(z, dz, n, vr, wr, C0, c[o + 8], sigma0, c[o + 2], w);
    mu += c[o + 3] * vr;
    double Fx = Fn * mu;
    double M = c[o + 9] * Fn * r * tanh(om / c[o + 10]);
    *tau_wheel -= Fx * r + M;
    *tau_car += Fx;
}

/* ---------------------------------------------------------------------------------------
 * the right-hand side
 */
__attribute__((noinline)) void rc_rhs(double t, const double *restrict y, double *restrict dy,
                                      const rc_model *m)
{
    const double *c = m->c;
    const int64_t *idx = m->idx;
    const int64_t nd = idx[I_ND];
    /* body angles and speeds: every body at ratio 1 to its DOF */
#define BODY(name, B) double th_##name = y[idx[B]], om_##name = y[nd + idx[B]], tau_##name = 0.0
    BODY(fw, B_FW); BODY(hub, B_HUB); BODY(P1, B_P1); BODY(P0, B_P0); BODY(P2, B_P2);
    BODY(S2, B_S2); BODY(S3, B_S3); BODY(P3, B_P3); BODY(P4, B_P4); BODY(P5, B_P5);
    BODY(FD1, B_FD1); BODY(S1, B_S1); BODY(G3, B_G3); BODY(G4, B_G4); BODY(G5, B_G5);
    BODY(G1, B_G1); BODY(G2, B_G2); BODY(FD2, B_FD2); BODY(wf, B_WF); BODY(wr, B_WR);
#undef BODY
    const double v = y[nd + idx[B_CAR]];
    double tau_car = 0.0;
    (void)th_wr;
    /* the elements in the order of rattle's kernels, so the torques on a body add up in
     * the same order */

    /* clutch damper flywheel -> hub: T = T_spring(phi) + k_h z + T_stop, elasto-plastic
     * bristle dz/dt = phidot (1 - alpha sign(phidot) z / z_ss), z_ss = T_h(phi) / k_h */
    {
        const double *pc = m->pc;
        double phi = th_fw - th_hub, phid = om_fw - om_hub;
        double Ts, Th, pen, Tc = 0.0;
        damper_characteristic(phi, pc, &Ts, &Th, &pen);
        if (pen != 0.0) { /* end-stop damping, limited by the stop's spring torque */
            double lim = (pen > 0.0 ? pc[P_KRIGHT] : pc[P_KLEFT]) * fabs(pen);
            Tc = mind(maxd(pc[P_CSTOP] * phid, -lim), lim);
        }
        double kh = pc[P_KH], z = y[idx[I_XCL]], z_ss = Th / kh;
        double al = elastoplastic_alpha(z, phid, z_ss, pc[P_BETA]);
        dy[idx[I_XCL]] = phid * (1.0 - al * z / z_ss * (phid > 0.0 ? 1.0 : -1.0));
        double T = Ts + kh * z + Tc;
        tau_fw -= T;
        tau_hub += T;
    }
    /* engine on the flywheel */
    tau_fw += engine_torque(t, th_fw, om_fw, c[C_THROTTLE], m->pe);
    /* gear meshes: 1st to 5th, final drive */
    mesh(c, M_1, th_P1, om_P1, th_G1, om_G1, &tau_P1, &tau_G1);
    mesh(c, M_2, th_P2, om_P2, th_G2, om_G2, &tau_P2, &tau_G2);
    mesh(c, M_3, th_G3, om_G3, th_P3, om_P3, &tau_G3, &tau_P3);
    mesh(c, M_4, th_G4, om_G4, th_P4, om_P4, &tau_G4, &tau_P4);
    mesh(c, M_5, th_G5, om_G5, th_P5, om_P5, &tau_G5, &tau_P5);
    mesh(c, M_FD, th_FD1, om_FD1, th_FD2, om_FD2, &tau_FD1, &tau_FD2);
    /* oil at the sump temperature: viscosity, density, dynamic viscosity */
    const double T_oil = c[C_OIL];
    const double nu = walther_viscosity(T_oil, c[C_OIL + 1], c[C_OIL + 2]);
    const double rho = oil_density(T_oil, c[C_OIL + 3], c[C_OIL + 4], c[C_OIL + 5]);
    const double eta = rho * nu;
    /* input shaft hub - P1 - P0 - P2 - S2 - S3, output shaft FD1 - S1 - G3 - G4 - G5,
     * half shafts FD2 - front wheels */
    shaft(c, S_IN0, th_hub, om_hub, th_P1, om_P1, &tau_hub, &tau_P1);
    shaft(c, S_IN1, th_P1, om_P1, th_P0, om_P0, &tau_P1, &tau_P0);
    shaft(c, S_IN2, th_P0, om_P0, th_P2, om_P2, &tau_P0, &tau_P2);
    shaft(c, S_IN3, th_P2, om_P2, th_S2, om_S2, &tau_P2, &tau_S2);
    shaft(c, S_IN4, th_S2, om_S2, th_S3, om_S3, &tau_S2, &tau_S3);
    shaft(c, S_OUT0, th_FD1, om_FD1, th_S1, om_S1, &tau_FD1, &tau_S1);
    shaft(c, S_OUT1, th_S1, om_S1, th_G3, om_G3, &tau_S1, &tau_G3);
    shaft(c, S_OUT2, th_G3, om_G3, th_G4, om_G4, &tau_G3, &tau_G4);
    shaft(c, S_OUT3, th_G4, om_G4, th_G5, om_G5, &tau_G4, &tau_G5);
    shaft(c, S_HALF, th_FD2, om_FD2, th_wf, om_wf, &tau_FD2, &tau_wf);
    /* synchronisers, open-state drag (the engaged one merged: c = 0) */
    synchroniser(c[SY_1], om_S1, om_G1, &tau_S1, &tau_G1);
    synchroniser(c[SY_2], om_S1, om_G2, &tau_S1, &tau_G2);
    synchroniser(c[SY_3], om_S2, om_P3, &tau_S2, &tau_P3);
    synchroniser(c[SY_4], om_S2, om_P4, &tau_S2, &tau_P4);
    synchroniser(c[SY_5], om_S3, om_P5, &tau_S3, &tau_P5);
    /* vehicle body: aero drag 1/2 rho_a C_D A v |v| and grade; the axle loads follow the
     * lagged acceleration a_est = (v - v_f) / tau_pitch, dv_f/dt = a_est */
    const double *cv = c + C_VEH;
    tau_car -= cv[0] * v * fabs(v) + cv[1];
    const int64_t xvf = idx[I_XVF];
    const double a_est = (v - y[xvf]) / cv[8];
    dy[xvf] = a_est;
    double F_zf, F_zr;
    axle_loads(cv[2], cv[3], cv[4], a_est, cv[5], cv[6], cv[7], &F_zf, &F_zr);
    /* needle bearings of the idle gears */
    bearing(c, BR_G1, nu, om_G1, om_S1, &tau_G1, &tau_S1);
    bearing(c, BR_G2, nu, om_G2, om_S1, &tau_G2, &tau_S1);
    bearing(c, BR_P3, nu, om_P3, om_S2, &tau_P3, &tau_S2);
    bearing(c, BR_P4, nu, om_P4, om_S2, &tau_P4, &tau_S2);
    bearing(c, BR_P5, nu, om_P5, om_S3, &tau_P5, &tau_S3);
    /* 2nd gear wheel churning in the sump (the housing is fixed) */
    tau_G2 -= churning(om_G2, nu, rho, m->pch);
    /* tyres on the front (driven) and rear wheels */
    tyre(c, T_FRONT, y + idx[I_XTF], dy + idx[I_XTF], (int)idx[I_NTF], m->wf, om_wf, v, F_zf,
         &tau_wf, &tau_car);
    tyre(c, T_REAR, y + idx[I_XTR], dy + idx[I_XTR], (int)idx[I_NTR], m->wr, om_wr, v, F_zr,
         &tau_wr, &tau_car);
    /* oil film between the 2nd gear and its shaft (Petroff): T = eta G (omega_G2 - omega_S1) */
    {
        double T = eta * c[C_SH_G2] * (om_G2 - om_S1);
        tau_G2 -= T;
        tau_S1 += T;
    }

    /* equations of motion: theta' = omega, M omega' = sum of the torques on the DOF */
    for (int64_t i = 0; i < nd; i++) {
        dy[i] = y[nd + i];
        dy[nd + i] = 0.0;
    }
    double *acc = dy + nd;
    acc[idx[B_FW]] += tau_fw;
    acc[idx[B_HUB]] += tau_hub;
    acc[idx[B_P1]] += tau_P1;
    acc[idx[B_P0]] += tau_P0;
    acc[idx[B_P2]] += tau_P2;
    acc[idx[B_S2]] += tau_S2;
    acc[idx[B_S3]] += tau_S3;
    acc[idx[B_P3]] += tau_P3;
    acc[idx[B_P4]] += tau_P4;
    acc[idx[B_P5]] += tau_P5;
    acc[idx[B_FD1]] += tau_FD1;
    acc[idx[B_S1]] += tau_S1;
    acc[idx[B_G3]] += tau_G3;
    acc[idx[B_G4]] += tau_G4;
    acc[idx[B_G5]] += tau_G5;
    acc[idx[B_G1]] += tau_G1;
    acc[idx[B_G2]] += tau_G2;
    acc[idx[B_FD2]] += tau_FD2;
    acc[idx[B_WF]] += tau_wf;
    acc[idx[B_WR]] += tau_wr;
    acc[idx[B_CAR]] += tau_car;
    for (int64_t i = 0; i < nd; i++)
        acc[i] *= m->invm[i];
    dy[idx[I_LED]] = 0.0; /* the energy ledger is rattle's bookkeeping, not physics */
    dy[idx[I_LED] + 1] = 0.0;
}

/* X, Xdot and the half gap b/2 of the six meshes (rattle's clearance order) */
static const int mesh_slot[RC_NCL] = {M_1, M_2, M_3, M_4, M_5, M_FD};
static const int mesh_a[RC_NCL] = {B_P1, B_P2, B_G3, B_G4, B_G5, B_FD1};
static const int mesh_b[RC_NCL] = {B_G1, B_G2, B_P3, B_P4, B_P5, B_FD2};

void rc_clearances(const double *y, const rc_model *m, double *X, double *V, double *H)
{
    const int64_t *idx = m->idx;
    const int64_t nd = idx[I_ND];
    for (int i = 0; i < RC_NCL; i++) {
        const double *cm = m->c + mesh_slot[i];
        int64_t a = idx[mesh_a[i]], b = idx[mesh_b[i]];
        X[i] = cm[0] * y[a] - cm[1] * y[b];
        V[i] = cm[0] * y[nd + a] - cm[1] * y[nd + b];
        H[i] = cm[4];
    }
}

/* the mesh force at (X, Xdot) of clearance element i: the peak force of a contact record */
static double clearance_force(const rc_model *m, int i, double X, double Xd)
{
    const double *cm = m->c + mesh_slot[i];
    return mesh_force(X, Xd, cm[4], cm[2], cm[3], (int)cm[5]);
}

/* nrep calls of rc_rhs at t + i 1e-12 (as monolithic_reference.rhs_time_ns's loops) */
double rc_rhs_loop(int64_t nrep, double t, const double *y, double *dy, const rc_model *m)
{
    double acc = 0.0;
    for (int64_t i = 0; i < nrep; i++) {
        rc_rhs(t + (double)i * 1e-12, y, dy, m);
        acc += dy[m->idx[I_ND]];
    }
    return acc;
}

int64_t rc_layout(int64_t *out, int64_t n)
{
    const int64_t v[] = {N_IDX, B_CAR, I_ND, I_LED, N_C, S_IN0, S_HALF, M_1, M_FD, SY_1,
                         SY_5, C_THROTTLE, C_OIL, C_VEH, BR_G1, BR_P5, C_SH_G2, T_FRONT,
                         T_REAR};
    int64_t k = (int64_t)(sizeof v / sizeof v[0]);
    for (int64_t i = 0; i < k && i < n; i++)
        out[i] = v[i];
    return k;
}

/* ---------------------------------------------------------------------------------------
 * DOPRI5 (Dormand & Prince 5(4), FSAL) with Hairer's dense output, as core/solvers/dopri5.py
 */
#define C2 (1.0 / 5.0)
#define C3 (3.0 / 10.0)
#define C4 (4.0 / 5.0)
#define C5 (8.0 / 9.0)
#define A21 (1.0 / 5.0)
#define A31 (3.0 / 40.0)
#define A32 (9.0 / 40.0)
#define A41 (44.0 / 45.0)
#define A42 (-56.0 / 15.0)
#define A43 (32.0 / 9.0)
#define A51 (19372.0 / 6561.0)
#define A52 (-25360.0 / 2187.0)
#define A53 (64448.0 / 6561.0)
#define A54 (-212.0 / 729.0)
#define A61 (9017.0 / 3168.0)
#define A62 (-355.0 / 33.0)
#define A63 (46732.0 / 5247.0)
#define A64 (49.0 / 176.0)
#define A65 (-5103.0 / 18656.0)
#define A71 (35.0 / 384.0)
#define A73 (500.0 / 1113.0)
#define A74 (125.0 / 192.0)
#define A75 (-2187.0 / 6784.0)
#define A76 (11.0 / 84.0)
#define E1 (71.0 / 57600.0)
#define E3 (-71.0 / 16695.0)
#define E4 (71.0 / 1920.0)
#define E5 (-17253.0 / 339200.0)
#define E6 (22.0 / 525.0)
#define E7 (-1.0 / 40.0)
#define D1 (-12715105075.0 / 11282082432.0)
#define D3 (87487479700.0 / 32700410799.0)
#define D4 (-10690763975.0 / 1880347072.0)
#define D5 (701980252875.0 / 199316789632.0)
#define D6 (-1453857185.0 / 822651844.0)
#define D7 (69997945.0 / 29380423.0)

/* one step from (t, y) with K[0] = f(t, y): fills ynew and K[1..6] (K[6] = f(t+h, ynew)) */
static void dopri5_step(const rc_model *m, int n, double t, const double *y, double h,
                        double *K[7], double *ytmp, double *ynew)
{
    double *k1 = K[0], *k2 = K[1], *k3 = K[2], *k4 = K[3], *k5 = K[4], *k6 = K[5];
    for (int i = 0; i < n; i++)
        ytmp[i] = y[i] + h * A21 * k1[i];
    rc_rhs(t + C2 * h, ytmp, k2, m);
    for (int i = 0; i < n; i++)
        ytmp[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    rc_rhs(t + C3 * h, ytmp, k3, m);
    for (int i = 0; i < n; i++)
        ytmp[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    rc_rhs(t + C4 * h, ytmp, k4, m);
    for (int i = 0; i < n; i++)
        ytmp[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    rc_rhs(t + C5 * h, ytmp, k5, m);
    for (int i = 0; i < n; i++)
        ytmp[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i]
                              + A65 * k5[i]);
    rc_rhs(t + h, ytmp, k6, m);
    for (int i = 0; i < n; i++)
        ynew[i] = y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i]
                              + A76 * k6[i]);
    rc_rhs(t + h, ynew, K[6], m);
}

/* error estimate of state i: the 5th-order solution less the embedded 4th-order one */
static inline double dopri5_error(double h, double *K[7], int i)
{
    return h * (E1 * K[0][i] + E3 * K[2][i] + E4 * K[3][i] + E5 * K[4][i] + E6 * K[5][i]
                + E7 * K[6][i]);
}

/* coefficients of the continuous extension over the accepted step */
static void dopri5_dense_prep(int n, const double *y, const double *ynew, double h,
                              double *K[7], double *D[5])
{
    for (int i = 0; i < n; i++) {
        double ydiff = ynew[i] - y[i];
        double bspl = h * K[0][i] - ydiff;
        D[0][i] = y[i];
        D[1][i] = ydiff;
        D[2][i] = bspl;
        D[3][i] = ydiff - h * K[6][i] - bspl;
        D[4][i] = h * (D1 * K[0][i] + D3 * K[2][i] + D4 * K[3][i] + D5 * K[4][i]
                       + D6 * K[5][i] + D7 * K[6][i]);
    }
}

/* y(t + s h), s in [0, 1] */
static inline void dopri5_dense(int n, double *D[5], double s, double *out)
{
    double s1 = 1.0 - s;
    for (int i = 0; i < n; i++)
        out[i] = D[0][i] + s * (D[1][i] + s1 * (D[2][i] + s * (D[3][i] + s1 * D[4][i])));
}

/* ---------------------------------------------------------------------------------------
 * contacts of the clearance elements (loop.py): region +1 (X >= b/2), -1 (X <= -b/2), 0
 */
typedef struct {
    double region, t_region, X, V, t_in, v_in;
    /* the step-end samples of |F| of the open contact that give its peak: the largest,
     * the one before it, the one after it, the last one (F < 0: none yet) */
    double f_max, t_max, f_before, t_before, f_after, t_after, f_last, t_last;
} contact;

typedef struct { /* what the event code needs of the solver */
    const rc_model *m;
    int n;
    double *y, *ytmp, **K, **Ks, **D, *sub_tmp, *sub_new;
    double X[RC_NCL], V[RC_NCL], H[RC_NCL];
    contact cl[RC_NCL];
    double *cls; /* time in contact per element: drive flank, coast flank */
    double *ev;
    int64_t *ev_pair;
    rc_run *r;
} events;

static inline double region_of(double X, double H)
{
    return X >= H ? 1.0 : (X <= -H ? -1.0 : 0.0);
}

static void open_contact(contact *c, double t_in, double v_in)
{
    c->t_in = t_in;
    c->v_in = v_in;
    c->f_max = c->f_before = c->f_after = c->f_last = -1.0;
}

static void sample_force(contact *c, double t, double F)
{
    if (F > c->f_max) {
        c->f_before = c->f_last;
        c->t_before = c->t_last;
        c->f_max = F;
        c->t_max = t;
        c->f_after = -1.0;
    } else if (c->f_after < 0.0) {
        c->f_after = F;
        c->t_after = t;
    }
    c->f_last = F;
    c->t_last = t;
}

/* the largest step-end |F|, raised to the vertex of the parabola through it and its two
 * neighbours when the vertex lies between them (NaN: no sample, a contact within a step) */
static double peak_force(const contact *c)
{
    double f1 = c->f_max, f0 = c->f_before, f2 = c->f_after;
    if (f1 < 0.0)
        return NAN;
    if (f0 < 0.0 || f2 < 0.0)
        return f1;
    double d0 = c->t_before - c->t_max, d2 = c->t_after - c->t_max;
    if (!(d0 < 0.0 && 0.0 < d2))
        return f1;
    double a = ((f0 - f1) / d0 - (f2 - f1) / d2) / (d0 - d2);
    double b = (f0 - f1) / d0 - a * d0;
    if (!(a < 0.0))
        return f1;
    double s = -b / (2.0 * a);
    if (s <= d0 || s >= d2)
        return f1;
    return f1 - b * b / (4.0 * a);
}

/* root s in [0, 1] of X_i(t + s h) = target on the dense output, Illinois method, to
 * |X - target| <= xtol; *v: Xdot_i there */
static double locate(events *e, double target, double Xa, double Xb, int i, double h,
                     double xtol, double *v)
{
    double a = 0.0, b = 1.0, fa = Xa - target, fb = Xb - target, s = 1.0;
    int side = 0;
    *v = 0.0;
    for (int it = 0; it < 80; it++) {
        s = fb == fa ? 0.5 * (a + b) : (a * fb - b * fa) / (fb - fa);
        dopri5_dense(e->n, e->D, s, e->ytmp);
        double Xc[RC_NCL], Vc[RC_NCL], Hc[RC_NCL];
        rc_clearances(e->ytmp, e->m, Xc, Vc, Hc);
        e->r->locate++;
        double fs = Xc[i] - target;
        *v = Vc[i];
        if (fabs(fs) <= xtol || (b - a) * h <= 1e-15)
            break;
        if (fs * fb > 0.0) {
            b = s;
            fb = fs;
            if (side == -1)
                fa *= 0.5;
            side = -1;
        } else {
            a = s;
            fa = fs;
            if (side == 1)
                fb *= 0.5;
            side = 1;
        }
    }
    return s;
}

/* Xdot at a crossing at t + s h: an entry from a step of the method to it (6 rhs), an
 * exit from the dense output */
static double impact_velocity(events *e, int i, double flank, double s, double t, double h,
                              double v_dense)
{
    if (e->cl[i].region == flank)
        return v_dense;
    memcpy(e->Ks[0], e->K[0], sizeof(double) * e->n); /* f(t, y) is the sub-step's first stage */
    dopri5_step(e->m, e->n, t, e->y, s * h, e->Ks, e->sub_tmp, e->sub_new);
    e->r->nfev += 6;
    double Xc[RC_NCL], Vc[RC_NCL], Hc[RC_NCL];
    rc_clearances(e->sub_new, e->m, Xc, Vc, Hc);
    return Vc[i];
}

/* element i crosses the boundary of flank (+1 / -1) at t_ev with Xdot v_ev: an exit writes
 * the contact's record, an entry opens a contact */
static void cross(events *e, int i, double flank, double t_ev, double v_ev)
{
    contact *c = &e->cl[i];
    rc_run *r = e->r;
    r->crossings++;
    if (c->region > 0.0)
        e->cls[2 * i] += t_ev - c->t_region;
    else if (c->region < 0.0)
        e->cls[2 * i + 1] += t_ev - c->t_region;
    c->t_region = t_ev;
    if (c->region == flank) {
        if (r->nev < r->nevbuf) {
            double *row = e->ev + RC_NEVC * r->nev;
            row[EV_T_IN] = c->t_in;
            row[EV_V_IN] = c->v_in;
            row[EV_T_OUT] = t_ev;
            row[EV_V_OUT] = v_ev;
            row[EV_F_PEAK] = peak_force(c);
            row[EV_FLANK] = flank;
            e->ev_pair[r->nev] = i;
        }
        r->nev++;
        c->region = 0.0;
        return;
    }
    c->region = flank;
    open_contact(c, t_ev, v_ev);
}

/* element i went from region r_old to r_new within the step: locate the crossings of +H
 * and -H and book them in time order */
static void crossings(events *e, int i, double r_old, double r_new, double H, double t,
                      double h, double Xa, double Xb, double xtol)
{
    double s_pos = -1.0, v_pos = 0.0, s_neg = -1.0, v_neg = 0.0;
    if ((r_old == 1.0) != (r_new == 1.0))
        s_pos = locate(e, H, Xa, Xb, i, h, xtol, &v_pos);
    if ((r_old == -1.0) != (r_new == -1.0))
        s_neg = locate(e, -H, Xa, Xb, i, h, xtol, &v_neg);
    if (s_pos >= 0.0 && s_neg >= 0.0 && s_neg < s_pos) {
        cross(e, i, -1.0, t + s_neg * h, impact_velocity(e, i, -1.0, s_neg, t, h, v_neg));
        s_neg = -1.0;
    }
    if (s_pos >= 0.0)
        cross(e, i, 1.0, t + s_pos * h, impact_velocity(e, i, 1.0, s_pos, t, h, v_pos));
    if (s_neg >= 0.0)
        cross(e, i, -1.0, t + s_neg * h, impact_velocity(e, i, -1.0, s_neg, t, h, v_neg));
    e->cl[i].region = r_new;
}

/* ---------------------------------------------------------------------------------------
 * the loop (core/solvers/loop.py's advance, without returning to Python)
 */
int64_t rc_solve(rc_run *r, const rc_model *m, double *y, const double *atol,
                 const double *rel, double *out_t, double *out_y, double *out_dy,
                 double *ev, int64_t *ev_pair, double *cls)
{
    const int n = (int)(m->idx[I_LED] + 2);
    double *work = malloc(sizeof(double) * (size_t)n * 23);
    double *K[7], *Ks[7], *D[5];
    for (int j = 0; j < 7; j++) {
        K[j] = work + j * n;
        Ks[j] = work + (7 + j) * n;
    }
    for (int j = 0; j < 5; j++)
        D[j] = work + (14 + j) * n;
    double *ytmp = work + 19 * n, *ynew = work + 20 * n;
    events e = {.m = m, .n = n, .y = y, .ytmp = ytmp, .K = K, .Ks = Ks, .D = D,
                .sub_tmp = work + 21 * n, .sub_new = work + 22 * n, .cls = cls, .ev = ev,
                .ev_pair = ev_pair, .r = r};
    const double t_end = r->t_end, dt = r->dt, hmax = r->hmax, rtol = r->rtol;
    const double safety = r->safety, facmin = r->facmin, facmax = r->facmax, beta = r->beta;
    const double expo = 0.2 - 0.75 * beta, n_ctrl = (double)r->n_ctrl;
    const double t_eps = 1e-12 * maxd(1.0, fabs(t_end));
    const double log_err_min = log(1e-4); /* err_old >= 1e-4 (Hairer's) */
    double t = r->t0, h = r->h0, log_err_old = log_err_min;
    int last_rejected = 0;
    int64_t k_sample = 0;
    r->steps = r->rejected = r->nsamp = r->nev = r->crossings = r->locate = 0;
    r->status = 1;

    rc_rhs(t, y, K[0], m); /* FSAL: later steps reuse the last stage */
    r->nfev = 1;
    if (r->events) {
        rc_clearances(y, m, e.X, e.V, e.H);
        for (int i = 0; i < RC_NCL; i++) {
            contact *c = &e.cl[i];
            c->region = e.H[i] > 0.0 ? region_of(e.X[i], e.H[i]) : 0.0;
            c->t_region = t;
            c->X = e.X[i];
            c->V = e.V[i];
            open_contact(c, t, NAN);
        }
    }
    /* the first sample is the state itself */
    double t_next = r->t0 + (double)k_sample * dt;
    while (t_next <= t + t_eps && t_next <= t_end + t_eps && r->nsamp < r->nbuf) {
        int64_t s = r->nsamp;
        out_t[s] = t;
        memcpy(out_y + s * n, y, sizeof(double) * n);
        if (r->sample_rhs)
            rc_rhs(t, y, out_dy + s * n, m);
        r->nsamp = s + 1;
        t_next = r->t0 + (double)++k_sample * dt;
    }

    for (;;) {
        if (t >= t_end - t_eps)
            break;
        if (r->nev >= r->nevbuf) {
            r->status = -4;
            break;
        }
        if (h > hmax)
            h = hmax;
        if (t + h > t_end)
            h = t_end - t;
        dopri5_step(m, n, t, y, h, K, ytmp, ynew);
        r->nfev += 6;
        /* error norm: RMS over the controlled states of err_i / (atol_i + rtol rel_i
         * max(|y_i|, |ynew_i|)) */
        double err = 0.0, total = 0.0;
        for (int i = 0; i < n; i++) {
            total += ynew[i];
            double sc = atol[i] + rtol * rel[i] * maxd(fabs(y[i]), fabs(ynew[i]));
            double q = dopri5_error(h, K, i) / sc;
            err += q * q;
        }
        err = sqrt(err / n_ctrl);
        if (!(err <= 1.0)) { /* rejected (also NaN): shrink, never grow */
            r->rejected++;
            double fac = isfinite(err) ? maxd(facmin, safety * pow(err, -expo)) : facmin;
            h = h * mind(fac, 1.0);
            last_rejected = 1;
            if (h < r->hmin) {
                r->status = -1;
                break;
            }
            continue;
        }
        if (!isfinite(total)) {
            r->status = -2;
            break;
        }
        r->steps++;
        int dense_ready = 0;
        if (r->events) { /* regions at the step's end; a change is located */
            double Xn[RC_NCL], Vn[RC_NCL], Hn[RC_NCL];
            rc_clearances(ynew, m, Xn, Vn, Hn);
            for (int i = 0; i < RC_NCL; i++) {
                double H = Hn[i];
                if (H <= 0.0)
                    continue;
                contact *c = &e.cl[i];
                double r_old = c->region, r_new = region_of(Xn[i], H);
                if (r_new != r_old) {
                    if (!dense_ready) {
                        dopri5_dense_prep(n, y, ynew, h, K, D);
                        dense_ready = 1;
                    }
                    crossings(&e, i, r_old, r_new, H, t, h, c->X, Xn[i], r->xtol * H);
                }
                if (r_new != 0.0)
                    sample_force(c, t + h, fabs(clearance_force(m, i, Xn[i], Vn[i])));
                c->X = Xn[i];
                c->V = Vn[i];
            }
        }
        /* samples in (t, t + h] on the dense output */
        t_next = r->t0 + (double)k_sample * dt;
        while (t_next <= t + h + t_eps && t_next <= t_end + t_eps && r->nsamp < r->nbuf) {
            if (!dense_ready) {
                dopri5_dense_prep(n, y, ynew, h, K, D);
                dense_ready = 1;
            }
            double s = (t_next - t) / h;
            if (s > 1.0)
                s = 1.0;
            int64_t k = r->nsamp;
            double *ys = out_y + k * n;
            dopri5_dense(n, D, s, ys);
            if (r->sample_rhs)
                rc_rhs(t_next, ys, out_dy + k * n, m);
            out_t[k] = t_next;
            r->nsamp = k + 1;
            t_next = r->t0 + (double)++k_sample * dt;
        }
        t = t + h;
        memcpy(y, ynew, sizeof(double) * n);
        memcpy(K[0], K[6], sizeof(double) * n); /* FSAL */
        /* PI controller: h *= clip(safety err^-expo err_old^beta, facmin, facmax), with
         * logarithms (loop.py: one log and one exp per step); no growth after a rejection */
        double fac, log_err;
        if (err == 0.0) {
            fac = facmax;
            log_err = log_err_min;
        } else {
            log_err = log(err);
            fac = safety * exp(beta * log_err_old - expo * log_err);
            fac = mind(facmax, maxd(facmin, fac));
        }
        if (last_rejected && fac > 1.0)
            fac = 1.0;
        log_err_old = maxd(log_err, log_err_min);
        h = h * fac;
        last_rejected = 0;
    }
    r->t = t;
    r->h = h;
    free(work);
    return r->status;
}
