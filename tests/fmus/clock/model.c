/* Test FMU: y = a + b*t, t the FMU's own time (the end of the last step). */
#include "cosim.h"

Status model_initialize(Instance *inst, ModelData *m) {
    (void)inst; (void)m;
    return STATUS_OK;
}

void model_calculate_outputs(const Instance *inst, ModelData *m, double t) {
    (void)inst;
    m->v.y = m->v.a + m->v.b * t;
}

Status model_do_step(Instance *inst, ModelData *m, double t, double h) {
    (void)inst; (void)m; (void)t; (void)h;
    return STATUS_OK;
}
