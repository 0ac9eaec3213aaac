/* The classical Runge-Kutta integrator of both plants (docs/model.md section 1, docs/vehicle.md
 * section 1): a communication step h in sub-steps of h_int, the last one shortened to land exactly
 * on t + h. Header only, so that each model's derivatives are inlined into the stages. */
#ifndef WINDQUAD_RK4_H
#define WINDQUAD_RK4_H

#include <math.h>

#define RK4_MAX_STATES 32

/* ds/dt of the model's state s into d; `model` is the model's own data. */
typedef void (*Rk4Derivatives)(const void *model, const double *s, double *d);

/* One step of dt, in place, of n <= RK4_MAX_STATES states. */
static inline void rk4_step(Rk4Derivatives f, const void *model, double *s, int n, double dt) {
    double k1[RK4_MAX_STATES], k2[RK4_MAX_STATES], k3[RK4_MAX_STATES], k4[RK4_MAX_STATES],
        tmp[RK4_MAX_STATES];
    int i;
    f(model, s, k1);
    for (i = 0; i < n; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
    f(model, tmp, k2);
    for (i = 0; i < n; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
    f(model, tmp, k3);
    for (i = 0; i < n; i++) tmp[i] = s[i] + dt * k3[i];
    f(model, tmp, k4);
    for (i = 0; i < n; i++) s[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

/* How many sub-steps of h_int make h (at least one; a rounding 1e-9 short of a whole one is one). */
static inline long rk4_substeps(double h, double h_int) {
    long n = (long)ceil(h / h_int - 1e-9);
    return n < 1 ? 1 : n;
}

/* The length of sub-step i of n: h_int, the last one what is left of h. */
static inline double rk4_substep(long i, long n, double h, double h_int) {
    return i < n - 1 ? h_int : h - (double)(n - 1) * h_int;
}

#endif
