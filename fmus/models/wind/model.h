#ifndef MODEL_H
#define MODEL_H

#include <stdint.h>

#include "model_vars.h"
#include "rng.h"

typedef struct {
    Variables v;
    Rng rng;           /* this instance's stream, seeded from v.seed */
    double t_start;    /* sample k of the turbulence belongs to t_start + k h_turb */
    int64_t k;         /* index of the turbulence sample the states hold */
    double u;          /* longitudinal Dryden output [m/s] */
    double xl[2];      /* lateral Dryden filter state (unit-intensity; output C x) */
    /* exact discretisation over one sample period, fixed at initialization */
    double a_u, b_u;   /* u[k+1] = a_u u[k] + b_u n[k] */
    double phi[2][2];  /* x[k+1] = phi x[k] + lq n[k] */
    double lq[2][2];   /* lower Cholesky factor of Q */
    double c[2];       /* lateral output row C (includes sigma_v) */
    Rng rng_w;         /* the vertical filter's own stream: the horizontal ones stay those of the 2-D model */
    double xw[2];      /* vertical Dryden filter state (second order, like the lateral one) */
    double phi_w[2][2], lq_w[2][2], c_w[2];
} ModelData;

#endif
