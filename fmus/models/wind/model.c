/* Wind, docs/model.md sections 2 and 6: W = W_o + Delta_W + W_turb + W_gust per axis
 * (paper eqs. 11-13 plus a 1-cosine gust and Dryden turbulence, MIL-F-8785C),
 * and a vertical component (docs/vehicle.md section 1): its own gust and Dryden filter, 0 by default.
 * The deterministic parts are closed forms of t; only the turbulence has state. */
#include <math.h>

#include "cosim.h"

static const double PI = 3.14159265358979323846;
/* the vertical filter's stream is seeded from seed ^ this (any fixed odd constant) */
static const uint64_t VERTICAL_STREAM = 0xd1b54a32d192ed03u;

/* Sample k holds on [t_start + k T, t_start + (k+1) T), its start reached
 * with the framework's tolerance for an importer that adds up its time. */
static int64_t sample_index(const Instance *inst, const ModelData *m, double t) {
    return (int64_t)floor(cosim_grid(inst, t, m->t_start, m->v.h_turb));
}

/* 1 - e^-x (1 + x + x^2/2), the regularised incomplete gamma P(3, x): the
 * direct form cancels to order x^3 for small x, so sum its series there. */
static double gamma3(double x) {
    double term = x * x * x / 6.0, sum = 0.0;
    int n;
    if (x >= 1.0) return 1.0 - exp(-x) * (1.0 + x + 0.5 * x * x);
    for (n = 4; n < 30; n++) {
        sum += term;
        term *= x / n;
    }
    return exp(-x) * sum;
}

/* The second-order (lateral and vertical) filter over T = h_turb: Phi, the
 * lower Cholesky factor of Q and the output row C for time constant tau and
 * intensity sigma. Q = P - Phi P Phi^T is written in closed form (same value)
 * because the difference itself loses all digits when T << tau: Q11 ~ T^3/3
 * against P11 = tau^3/4. */
static void second_order(double T, double tau, double sigma, double phi[2][2], double lq[2][2], double c[2]) {
    double r = T / tau, e = exp(-r), x = 2.0 * r;
    double q11, q12, q22;
    phi[0][0] = e * (1.0 + r);
    phi[0][1] = e * T;
    phi[1][0] = -e * r / tau;
    phi[1][1] = e * (1.0 - r);
    q11 = tau * tau * tau / 4.0 * gamma3(x);
    q12 = 0.5 * T * T * exp(-x);
    q22 = tau / 4.0 * (-expm1(-x) + exp(-x) * (x - 0.5 * x * x));  /* 1 - e^-x (1 - x + x^2/2) */
    lq[0][0] = sqrt(q11);
    lq[0][1] = 0.0;
    lq[1][0] = q12 / lq[0][0];
    lq[1][1] = sqrt(fmax(0.0, q22 - lq[1][0] * lq[1][0]));
    c[0] = sigma * sqrt(tau) / (tau * tau);
    c[1] = sigma * sqrt(tau) * sqrt(3.0) / tau;
}

/* Exact discretisation over T = h_turb (docs/model.md section 6). */
static void discretise(ModelData *m, double tau_u, double tau_v, double tau_w) {
    const Variables *v = &m->v;
    double T = v->h_turb;
    m->a_u = exp(-T / tau_u);
    m->b_u = v->sigma_u * sqrt(-expm1(-2.0 * T / tau_u));  /* sigma_u sqrt(1 - a^2) */
    second_order(T, tau_v, v->sigma_v, m->phi, m->lq, m->c);
    second_order(T, tau_w, v->sigma_w, m->phi_w, m->lq_w, m->c_w);
}

/* One sample period. The filters always draw, in a fixed order, so each
 * axis sees the same noise whether or not another one is switched on; the
 * vertical filter draws from its own stream, so that the horizontal ones are
 * those of the 2-D model, number for number. */
static void advance(ModelData *m) {
    double n0 = rng_normal(&m->rng), n1 = rng_normal(&m->rng), n2 = rng_normal(&m->rng);
    double x0 = m->xl[0], x1 = m->xl[1];
    m->u = m->a_u * m->u + m->b_u * n0;
    m->xl[0] = m->phi[0][0] * x0 + m->phi[0][1] * x1 + m->lq[0][0] * n1;
    m->xl[1] = m->phi[1][0] * x0 + m->phi[1][1] * x1 + m->lq[1][0] * n1 + m->lq[1][1] * n2;
    {
        double n3 = rng_normal(&m->rng_w), n4 = rng_normal(&m->rng_w), z0 = m->xw[0], z1 = m->xw[1];
        m->xw[0] = m->phi_w[0][0] * z0 + m->phi_w[0][1] * z1 + m->lq_w[0][0] * n3;
        m->xw[1] = m->phi_w[1][0] * z0 + m->phi_w[1][1] * z1 + m->lq_w[1][0] * n3 + m->lq_w[1][1] * n4;
    }
    m->k++;
}

/* May run several times in initialization mode: everything restarts from the seed. */
Status model_initialize(Instance *inst, ModelData *m) {
    double tau_u = m->v.L_u / m->v.V_turb, tau_v = m->v.L_v / m->v.V_turb, tau_w = m->v.L_w / m->v.V_turb;
    if (!(tau_u > 0.0 && tau_v > 0.0 && tau_w > 0.0 && isfinite(m->v.h_turb / tau_u) &&
          isfinite(m->v.h_turb / tau_v) && isfinite(m->v.h_turb / tau_w))) {
        cosim_error(inst, "wind: L_u/V_turb = %g s, L_v/V_turb = %g s and L_w/V_turb = %g s must be positive "
                    "and not tiny against h_turb = %g s", tau_u, tau_v, tau_w, m->v.h_turb);
        return STATUS_ERROR;
    }
    discretise(m, tau_u, tau_v, tau_w);
    rng_seed(&m->rng, (uint64_t)m->v.seed);
    rng_seed(&m->rng_w, (uint64_t)m->v.seed ^ VERTICAL_STREAM);
    m->t_start = inst->start_time;
    m->k = 0;
    /* stationary start: u[0] ~ N(0, sigma_u^2), x[0] ~ N(0, P) with P = diag(tau^3/4, tau/4) */
    m->u = m->v.sigma_u * rng_normal(&m->rng);
    m->xl[0] = 0.5 * tau_v * sqrt(tau_v) * rng_normal(&m->rng);
    m->xl[1] = 0.5 * sqrt(tau_v) * rng_normal(&m->rng);
    m->xw[0] = 0.5 * tau_w * sqrt(tau_w) * rng_normal(&m->rng_w);
    m->xw[1] = 0.5 * sqrt(tau_w) * rng_normal(&m->rng_w);
    return STATUS_OK;
}

/* The 1-cosine gust on [t_g, t_g + d_g]: zero at both ends, so the tolerance
 * of the window only keeps rounding from adding a spurious 1e-30 or so. */
static double gust(const Instance *inst, double A, double t, double t_g, double d_g) {
    if (!cosim_reached(inst, t, t_g) || cosim_reached(inst, t, t_g + d_g)) return 0.0;
    return 0.5 * A * (1.0 - cos(2.0 * PI * (t - t_g) / d_g));
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    Variables *v = &m->v;
    bool after = cosim_reached(inst, t, v->t_change);  /* t = 20 may arrive as 19.9999999999998 */
    v->static_x = after ? v->w1_x : v->w0_x;  /* W_o: what the adaptive law can estimate */
    v->static_y = after ? v->w1_y : v->w0_y;
    v->wind_x = (after ? v->w1_x : v->w0_x) + v->a_x * sin(v->om_x * t + v->ph_x) +
                gust(inst, v->gust_x, t, v->t_g, v->d_g);
    v->wind_y = (after ? v->w1_y : v->w0_y) + v->a_y * sin(v->om_y * t + v->ph_y) +
                gust(inst, v->gust_y, t, v->t_g, v->d_g);
    if (v->sigma_u > 0.0) v->wind_x += m->u;  /* longitudinal component on x */
    if (v->sigma_v > 0.0) v->wind_y += m->c[0] * m->xl[0] + m->c[1] * m->xl[1];  /* lateral on y */
    v->wind_z = gust(inst, v->gust_z, t, v->t_g, v->d_g);
    if (v->sigma_w > 0.0) v->wind_z += m->c_w[0] * m->xw[0] + m->c_w[1] * m->xw[1];  /* vertical */
}

/* Bring the turbulence to the sample that holds at t + h, one period at a time. */
Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    int64_t target = sample_index(inst, m, t + h);
    while (m->k < target) advance(m);
    return STATUS_OK;
}
