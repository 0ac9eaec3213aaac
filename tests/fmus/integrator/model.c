/* Test FMU: explicit Euler with the held input, which is exact for a held u:
 * x(t + h) = x(t) + u*h. fail_at and discard_at inject the two non-OK outcomes. */
#include "cosim.h"

Status model_initialize(Instance *inst, ModelData *m) {
    (void)inst;
    m->x = m->v.x0;
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    (void)t;
    m->v.x = m->x;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    if (m->v.fail_at >= 0.0 && cosim_reached(inst, t, m->v.fail_at)) {
        cosim_error(inst, "integrator: injected failure at t=%g (fail_at=%g)", t, m->v.fail_at);
        return STATUS_ERROR;
    }
    if (m->v.discard_at >= 0.0 && cosim_reached(inst, t, m->v.discard_at)) {
        cosim_log(inst, STATUS_DISCARD, "logStatusWarning", "integrator: injected discard at t=%g (discard_at=%g)",
                  t, m->v.discard_at);
        return STATUS_DISCARD;
    }
    m->x += m->v.u * h;
    return STATUS_OK;
}
