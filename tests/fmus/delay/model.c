/* Test FMU: unit delay. y does not depend on u at the same instant. */
#include "cosim.h"

Status model_initialize(Instance *inst, ModelData *m) {
    (void)inst;
    m->held = m->v.y0;
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    (void)t;
    m->v.y = m->held;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    (void)inst; (void)t; (void)h;
    m->held = m->v.u;
    return STATUS_OK;
}
