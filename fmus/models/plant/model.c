/* Kinematic quadrotor, docs/model.md section 1: the equations and nothing else. */
#include <math.h>

#include "cosim.h"
#include "rk4.h"

typedef char state_fits_rk4[N_STATES <= RK4_MAX_STATES ? 1 : -1];  /* rk4.h's stage arrays */

static double sat(double u, double limit) { return fmax(-limit, fmin(limit, u)); }

/* With T_v = 0 the airspeed is algebraic: the saturated command. */
static double airspeed(const Variables *v, const double s[N_STATES]) {
    return v->T_v > 0.0 ? s[S_VA] : sat(v->v_q, v->v_max);
}

static void derivatives(const void *model, const double *s, double *d) {
    const Variables *v = (const Variables *)model;
    /* psi read once: d may alias s for the compiler, which then cannot pair cos and sin into one sincos */
    double va = airspeed(v, s), psi = s[S_PSI], c = cos(psi), sn = sin(psi);
    d[S_X] = va * c + v->wind_x;
    d[S_Y] = va * sn + v->wind_y;
    d[S_PSI] = s[S_R];
    d[S_R] = sat(v->tau_psi, v->tau_max) / v->I_z;
    d[S_VA] = v->T_v > 0.0 ? (sat(v->v_q, v->v_max) - s[S_VA]) / v->T_v : 0.0;
}

Status model_initialize(Instance *inst, ModelData *m) {
    (void)inst;
    m->s[S_X] = m->v.x0;
    m->s[S_Y] = m->v.y0;
    m->s[S_PSI] = m->v.psi0;
    m->s[S_R] = m->v.r0;
    m->s[S_VA] = m->v.v_a0;
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    Variables *v = &m->v;
    (void)t;
    v->x = m->s[S_X];
    v->y = m->s[S_Y];
    v->psi = m->s[S_PSI];
    v->r = m->s[S_R];
    v->v_a = airspeed(v, m->s);
    v->vx = v->v_a * cos(v->psi) + v->wind_x;
    v->vy = v->v_a * sin(v->psi) + v->wind_y;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    /* n sub-steps of h_int, the last one shortened to land exactly on t + h */
    long n = rk4_substeps(h, m->v.h_int), i;
    (void)inst; (void)t;
    for (i = 0; i < n; i++) rk4_step(derivatives, &m->v, m->s, N_STATES, rk4_substep(i, n, h, m->v.h_int));
    return STATUS_OK;
}
