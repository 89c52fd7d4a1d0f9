/* The reference car (models/reference.yaml) written by hand in C, and its DOPRI5.
 *
 * Parameters arrive as the flat arrays that benchmarks/monolithic_reference.py builds
 * (build(lay)): c (scalars by element, slots below), idx (the DOF of each body, sizes and
 * state offsets), invm (1/M per DOF), pe, pc, pch (packed parameters of the engine, the
 * clutch damper and the churning drag, in the blocks' own layouts), wf, wr (load shares of
 * the tyre patch elements). The slot numbers must equal monolithic_reference's: the
 * benchmark reads them back with rc_layout() and compares.
 *
 * The state vector is rattle's layout of the model: DOF angles, DOF speeds, internal states
 * (clutch bristle z, vehicle v_f, 8 + 8 tyre patch deflections), then the two energy-ledger
 * states, whose derivatives this rhs sets to 0 (they are rattle's bookkeeping).
 */
#ifndef RATTLE_C_REFERENCE_H
#define RATTLE_C_REFERENCE_H

#include <stdint.h>

/* idx: the DOF of each body (the housing is fixed), then sizes and state offsets */
enum {
    B_FW, B_HUB, B_P1, B_P0, B_P2, B_S2, B_S3, B_P3, B_P4, B_P5, B_FD1, B_S1, B_G3, B_G4,
    B_G5, B_G1, B_G2, B_FD2, B_WF, B_WR, B_CAR,
    I_ND, I_XCL, I_XVF, I_XTF, I_NTF, I_XTR, I_NTR, I_LED,
    N_IDX
};

/* c: scalar parameters by element */
enum {
    S_IN0 = 0, S_IN1 = 2, S_IN2 = 4, S_IN3 = 6, S_IN4 = 8,       /* shafts: k, c */
    S_OUT0 = 10, S_OUT1 = 12, S_OUT2 = 14, S_OUT3 = 16, S_HALF = 18,
    M_1 = 20, M_2 = 27, M_3 = 34, M_4 = 41, M_5 = 48, M_FD = 55, /* meshes: R_a, R_b, k, c,
                                                                    b/2, law, arm on a */
    SY_1 = 62, SY_2, SY_3, SY_4, SY_5,                           /* open drag (0: engaged) */
    C_THROTTLE = 67,
    C_OIL = 68,    /* T, A, B, rho_ref, T_rho_ref, expansion */
    C_VEH = 74,    /* 1/2 rho_a C_D A, m g sin(grade), m, g, grade, L_a, L_b, H, tau_pitch */
    BR_G1 = 83, BR_G2 = 86, BR_P3 = 89, BR_P4 = 92, BR_P5 = 95,  /* c_high, T_low, w_eps */
    C_SH_G2 = 98,  /* oil film geometry coefficient (times eta: N m s/rad) */
    T_FRONT = 99, T_REAR = 110, /* r, sigma0, sigma1, sigma2, mu_c, mu_s, v_s, lambda, N/L,
                                   f_rr, omega_eps */
    N_C = 121
};

#define RC_NCL 6        /* clearance elements: mesh1..mesh5, final (rattle's order) */
#define RC_NEVC 6       /* columns of a contact record */
enum { EV_T_IN, EV_V_IN, EV_T_OUT, EV_V_OUT, EV_F_PEAK, EV_FLANK };

typedef struct {
    const double *c;
    const int64_t *idx;
    const double *invm, *pe, *pc, *pch, *wf, *wr;
} rc_model;

/* one run of rc_solve: settings in, counters out */
typedef struct {
    /* in */
    double t0, t_end, h0, hmax, hmin, rtol, dt;   /* dt: sample interval */
    double safety, facmin, facmax, beta, xtol;    /* xtol: event tolerance, times b/2 */
    int64_t n_ctrl;      /* states in the error norm (finite atol) */
    int64_t events;      /* 1: locate the clearance crossings and record the contacts */
    int64_t sample_rhs;  /* 1: evaluate f at each sample (rattle does, for its outputs) */
    int64_t nbuf;        /* rows of out_t / out_y / out_dy */
    int64_t nevbuf;      /* rows of ev / ev_pair */
    /* out */
    double t, h;
    int64_t status;      /* 1 done, -1 step too small, -2 non-finite, -4 event buffer full */
    int64_t steps, rejected, nfev, nsamp, nev, crossings, locate;
} rc_run;

void rc_rhs(double t, const double *y, double *dy, const rc_model *m);
void rc_clearances(const double *y, const rc_model *m, double *X, double *V, double *H);
double rc_rhs_loop(int64_t nrep, double t, const double *y, double *dy, const rc_model *m);
int64_t rc_solve(rc_run *r, const rc_model *m, double *y, const double *atol,
                 const double *rel, double *out_t, double *out_y, double *out_dy,
                 double *ev, int64_t *ev_pair, double *cls);
int64_t rc_layout(int64_t *out, int64_t n);

#endif
