/* Disturbance-observer (DOB) controller, as a discrete law at h_c, with the
 * heading loop of docs/model.md section 4. The paper (Escareno et al.) cites a
 * disturbance-observer approach as its reference [5]; this is a kinematic
 * version of the idea, not that reference's design.
 *
 * Model for the observer: the plant kinematics (docs/model.md section 1, T_v = 0)
 *   zeta' = R(psi) sat(v_q) + W = u_r + d,
 * with u_r the command the plant can realise (u scaled to |u_r| <= v_max) and
 * d = W + (R(psi) sat(v_q) - u_r) the lumped disturbance: the wind plus the
 * effect of the heading mismatch psi != psi_d (docs/model.md section 7).
 * Observer, in the form of the nonlinear disturbance observer of W.-H. Chen,
 * D. J. Ballance, P. J. Gawthrop, J. O'Reilly, "A nonlinear disturbance
 * observer for robotic manipulators", IEEE Trans. Ind. Electron. 47(4), 2000
 * (see also W.-H. Chen, J. Yang, L. Guo, S. Li, "Disturbance-observer-based
 * control and related methods - an overview", IEEE Trans. Ind. Electron.
 * 63(2), 2016), with the gain function p(zeta) = L zeta:
 *   d_hat = z + L zeta,  z' = -L (z + L zeta + u_r)   =>   d_hat' = L (d - d_hat).
 * It uses the position measurement only: the velocity (and with it d) is what
 * the observer reconstructs; the reference velocity is feedforward only.
 *
 * Discrete form. Over one sample interval u_r is held; with d taken constant
 * there, zeta_k - zeta_{k-1} = h_c (u_r,k-1 + d), so the interval's d is
 * measured by d_m = (zeta_k - zeta_{k-1}) / h_c - u_r,k-1, and the exact
 * solution of d_hat' = L (d_m - d_hat) over h_c is
 *   d_hat_k = a d_hat_{k-1} + (1 - a) d_m,   a = exp(-L h_c).
 * (This is the z form above with L replaced by L_d = (1 - a)/h_c -> L as
 * h_c -> 0; the increment form avoids subtracting the large L zeta terms.)
 * For a constant d, d_hat_k - d = a^k (d_hat_0 - d): exponential at rate L.
 *
 * At a sample k, with S = (x - x_d, y - y_d) and per axis i:
 *   if k > 0: d_hat_i = a d_hat_i + (1 - a) ((zeta_i - zeta_prev_i) / h_c - u_prev_i)
 *   u_i = -K_p_i S_i - d_hat_i + v_d_i           (v_d = (vx_d, vy_d))
 *   outputs: v_q, psi_d, tau_psi from u (shared heading loop below),
 *            w_hat = d_hat (used at this sample), s = S
 *   then zeta_prev = (x, y); u_prev = u min(1, v_max / |u|).
 * With d_hat = d the error obeys S' = -K_p S: the estimate error d - d_hat
 * decays at L and S follows at K_p. d_hat starts at (d_hat_x0, d_hat_y0);
 * with L = 0 it stays there, and the law is fmus/models/controller with
 * adaptive = false, sliding = false, W_hat = d_hat_0 (the tests check it).
 *
 * The initial outputs (initialization mode) are those of sample 0 from the
 * initial inputs, computed without committing. */
#include <math.h>

#include "cosim.h"


/* One sample: writes the outputs into v and advances c to the next sample. */
void law_sample(Variables *v, LawState *c, bool fresh) {
    const double S[2] = {v->x - v->x_d, v->y - v->y_d};
    const double zeta[2] = {v->x, v->y};
    const double vd[2] = {v->vx_d, v->vy_d};
    const double Kp[2] = {v->K_p_x, v->K_p_y};
    double u[2], norm, scale;
    int i;

    /* A position is a measurement only at the first sample of a communication step: the
     * later ones see it held. The displacement since the last measurement, over T, is what
     * the held command u_prev and d made of it (T = h_c when every sample is fresh). */
    if (c->hd.started && fresh) {
        const double T = (double)c->since * v->h_c;
        const double a = exp(-v->L * T), one_minus_a = -expm1(-v->L * T);
        for (i = 0; i < 2; i++)  /* exact for d constant over the interval: d_hat' = L (d_m - d_hat) */
            c->d_hat[i] = a * c->d_hat[i] + one_minus_a * ((zeta[i] - c->zeta_prev[i]) / T - c->u_prev[i]);
    }
    for (i = 0; i < 2; i++) u[i] = -Kp[i] * S[i] - c->d_hat[i] + vd[i];
    heading_sample(v, &c->hd, u);
    v->w_hat_x = c->d_hat[0];
    v->w_hat_y = c->d_hat[1];
    v->s_x = S[0];
    v->s_y = S[1];

    /* what the plant realises: its speed saturation is not a disturbance (no windup); the
     * plant holds the last sample's command until the next step */
    norm = hypot(u[0], u[1]);
    scale = norm > v->v_max ? v->v_max / norm : 1.0;
    if (fresh) {
        for (i = 0; i < 2; i++) c->zeta_prev[i] = zeta[i];
        c->since = 0;
    }
    c->since++;
    for (i = 0; i < 2; i++) c->u_prev[i] = scale * u[i];
}

/* The law's start from the parameters (heading.c rebuilds the rest). */
void law_reset(const Variables *v, LawState *c) {
    c->d_hat[0] = v->d_hat_x0;
    c->d_hat[1] = v->d_hat_y0;
}
