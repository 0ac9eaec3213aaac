/* Reference trajectory, docs/model.md section 3: zeta_d(t) and its exact first and
 * second derivatives, which the controller uses as feed-forward (u contains
 * zeta_d'). Everything is a closed form in the absolute FMU time t, so
 * outputs never drift and do_step has nothing to advance. */
#include <math.h>

#include "cosim.h"

enum { SHAPE_LINE, SHAPE_SINUSOID, SHAPE_CIRCLE, SHAPE_EIGHT };

Status model_initialize(Instance *inst, ModelData *m) {
    /* shape and R are range-checked when set (min/max in model.toml) */
    (void)inst; (void)m;
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    Variables *v = &m->v;
    double w = v->V / v->R;  /* angular rate of the circle and figure-eight */
    double px = 0.0, py = 0.0, vx = 0.0, vy = 0.0, ax = 0.0, ay = 0.0;
    switch (v->shape) {
    case SHAPE_LINE:
        vx = v->V * cos(v->chi);
        vy = v->V * sin(v->chi);
        px = vx * t;
        py = vy * t;
        break;
    case SHAPE_SINUSOID:
        px = v->V * t;
        vx = v->V;
        py = v->A * sin(v->Om * t);
        vy = v->A * v->Om * cos(v->Om * t);
        ay = -v->A * v->Om * v->Om * sin(v->Om * t);
        break;
    case SHAPE_CIRCLE:
        /* centre (x0, y0 + R): at t = 0 on the start point, heading +x, turning left */
        px = v->R * sin(w * t);
        py = v->R * (1.0 - cos(w * t));
        vx = v->V * cos(w * t);
        vy = v->V * sin(w * t);
        ax = -v->V * w * sin(w * t);
        ay = v->V * w * cos(w * t);
        break;
    case SHAPE_EIGHT:
        /* lemniscate of Gerono: y runs at twice the rate of x, so the speed is not constant */
        px = v->R * sin(w * t);
        py = 0.5 * v->R * sin(2.0 * w * t);
        vx = v->V * cos(w * t);
        vy = v->V * cos(2.0 * w * t);
        ax = -v->V * w * sin(w * t);
        ay = -2.0 * v->V * w * sin(2.0 * w * t);
        break;
    default:
        break;  /* unreachable: shape is limited to [0, 3] when set */
    }
    v->x_d = v->x0 + px;
    v->y_d = v->y0 + py;
    v->vx_d = vx;
    v->vy_d = vy;
    v->ax_d = ax;
    v->ay_d = ay;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    (void)inst; (void)m; (void)t; (void)h;
    return STATUS_OK;
}
