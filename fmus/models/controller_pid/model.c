/* PID position controller per axis, as a discrete law at h_c, with the
 * heading loop of docs/model.md section 4.
 *
 * At a sample k, with S = (x - x_d, y - y_d) and per axis i:
 *   D_i = (T_d_f D_i + (S_i - S_prev_i)) / (T_d_f + h_c)   (D = 0 at the first sample)
 *   u_i = -K_p_i S_i - K_i_i I_i - K_d_i D_i + v_d_i         (v_d = (vx_d, vy_d))
 *   outputs: v_q, psi_d, tau_psi from u (shared heading loop below),
 *            w_hat_i = K_i_i I_i (the integral term used at this sample), s = S
 *   then I_i = clamp(I_i + h_c S_i, -i_max, i_max); S_prev = S.
 * D is the filtered derivative D(s) = s / (T_d_f s + 1) S, i.e. T_d_f D' + D = S',
 * discretised with the backward difference s ~ (1 - q^-1) / h_c (the
 * derivative filter and its backward-difference implementation as in
 * K. J. Astrom and T. Hagglund, Advanced PID Control, ISA 2006, and
 * K. J. Astrom and B. Wittenmark, Computer-Controlled Systems, 3rd ed. 1997):
 * stable for every T_d_f >= 0, T_d_f = 0 gives the difference quotient. The
 * first sample has no predecessor and takes D = 0 (no derivative kick). The
 * integral is forward Euler, as W_hat in docs/model.md section 4; the anti-windup
 * clamps the integral state to [-i_max, i_max] (a simple form of the anti-windup
 * schemes discussed by Astrom and Hagglund).
 *
 * Wind estimate: with psi = psi_d the kinematics are zeta' = u + W, so in a
 * steady state S = 0, S' = 0: 0 = -K_i I + W, hence W = K_i I. The integral
 * term therefore plays the part of the paper's W_hat (u contains -w_hat, as in
 * eq. 23), and with K_d = 0 and i_max large this law is the paper's adaptive
 * controller without sliding term, Lambda = K_i (the tests check it).
 * Closed loop (kinematic, psi = psi_d, K_d = 0): S'' + K_p S' + K_i S = W',
 * so K_p = 1, K_i = 0.25 is critically damped with a double pole at -0.5 1/s.
 *
 * The initial outputs (initialization mode) are those of sample 0 from the
 * initial inputs, computed without committing; I starts at 0. */
#include <math.h>

#include "cosim.h"


/* One sample: writes the outputs into v and advances c to the next sample. */
void law_sample(Variables *v, LawState *c, bool fresh) {
    (void)fresh;  /* held inputs change nothing in this law */
    const double S[2] = {v->x - v->x_d, v->y - v->y_d};
    const double vd[2] = {v->vx_d, v->vy_d};
    const double Kp[2] = {v->K_p_x, v->K_p_y}, Ki[2] = {v->K_i_x, v->K_i_y}, Kd[2] = {v->K_d_x, v->K_d_y};
    double u[2], w_hat[2];
    int i;

    for (i = 0; i < 2; i++) {
        /* filtered derivative, backward Euler of T_d_f D' + D = S' */
        c->deriv[i] = c->hd.started ? (v->T_d_f * c->deriv[i] + (S[i] - c->s_prev[i])) / (v->T_d_f + v->h_c) : 0.0;
        w_hat[i] = Ki[i] * c->integ[i];
        u[i] = -Kp[i] * S[i] - w_hat[i] - Kd[i] * c->deriv[i] + vd[i];
    }
    heading_sample(v, &c->hd, u);
    v->w_hat_x = w_hat[0];
    v->w_hat_y = w_hat[1];
    v->s_x = S[0];
    v->s_y = S[1];

    for (i = 0; i < 2; i++) {
        c->integ[i] = sat(c->integ[i] + v->h_c * S[i], v->i_max);  /* anti-windup by clamping */
        c->s_prev[i] = S[i];
    }
}

/* The law's start from the parameters (heading.c rebuilds the rest). */
void law_reset(const Variables *v, LawState *c) {
    (void)v;
    (void)c;  /* I, D and S_prev start at 0 */
}
