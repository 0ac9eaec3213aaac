/* anytype, FMI 2.0 co-simulation: every FMI 2.0 type, time events, terminate
 * by discard (fmi2Terminated). Hand-written for the master's tests (see README.md). */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
typedef void (*Logger)(void *env, const char *instance, int status, const char *category, const char *message, ...);
typedef struct { Logger logger; void *alloc; void *free; void *step_finished; void *env; } Callbacks;
enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3 };
enum { INSTANTIATED, INITIALIZATION, STEP, TERMINATED };

typedef struct {
    double time, f64_in, f64_out;
    int32_t i32_in, i32_out;
    int b_in, b_out;
    char s_in[256], s_out[256];
    int32_t e_in, e_out, k;
    double kt, kt_out;
    int32_t ticks;
    double t_event, t_stop;
    int state, terminated;
    Logger log;
    void *env;
} M;

enum { R, I, B, S };
typedef struct { int type; size_t off; char causality; } Var;
#define V(T, F, C) {T, offsetof(M, F), C}
static const Var VARS[] = {
    V(R, time, 't'), V(R, f64_in, 'i'), V(R, f64_out, 'o'), V(I, i32_in, 'i'), V(I, i32_out, 'o'), V(B, b_in, 'i'),
    V(B, b_out, 'o'), V(S, s_in, 'i'), V(S, s_out, 'o'), V(I, e_in, 'i'), V(I, e_out, 'o'), V(I, k, 'p'),
    V(R, kt, 'T'), V(R, kt_out, 'o'), V(I, ticks, 'o'), V(R, t_event, 'p'), V(R, t_stop, 'p'),
};
#define NVARS (sizeof VARS / sizeof VARS[0])

static void err(M *m, const char *msg) { if (m->log) m->log(m->env, "anytype", ERROR, "logStatusError", "%s", msg); }

static void calc(M *m) {
    m->f64_out = m->f64_in + m->time;
    m->i32_out = m->i32_in;
    m->b_out = !m->b_in;
    memcpy(m->s_out, m->s_in, sizeof m->s_in);
    m->e_out = m->e_in;
    m->kt_out = m->kt;
}

static void defaults(M *m) {
    Logger log = m->log; void *env = m->env;
    memset(m, 0, sizeof *m);
    m->log = log; m->env = env;
    m->f64_in = 1.25; m->i32_in = -2000000000; strcpy(m->s_in, "abc"); m->e_in = 2; m->k = 1; m->kt = 0.5;
    m->t_event = 0.5; m->t_stop = 1e300;
    calc(m);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return OK;
}
EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res, const Callbacks *cb,
                             int visible, int logging) {
    (void)name; (void)res; (void)visible; (void)logging;
    if (type != 1 || !guid || strcmp(guid, "{5b0c27a4-8a0e-4a6f-9a7e-2f1c0d6b9e21}") != 0) return NULL;
    M *m = calloc(1, sizeof(M));
    if (!m) return NULL;
    m->log = cb ? cb->logger : NULL; m->env = cb ? cb->env : NULL;
    defaults(m);
    return m;
}
EXPORT void fmi2FreeInstance(void *c) { free(c); }
EXPORT int fmi2SetupExperiment(void *c, int tolDef, double tol, double start, int stopDef, double stop) {
    M *m = c; (void)tolDef; (void)tol; (void)stopDef; (void)stop; m->time = start; calc(m); return OK;
}
EXPORT int fmi2EnterInitializationMode(void *c) { ((M *)c)->state = INITIALIZATION; return OK; }
EXPORT int fmi2ExitInitializationMode(void *c) { ((M *)c)->state = STEP; calc(c); return OK; }
EXPORT int fmi2Terminate(void *c) { ((M *)c)->state = TERMINATED; return OK; }
EXPORT int fmi2Reset(void *c) { defaults(c); return OK; }

static int io(M *m, int type, const unsigned vr[], size_t n, void *values, bool set) {
    for (size_t j = 0; j < n; j++) {
        if (vr[j] >= NVARS || VARS[vr[j]].type != type) { err(m, "wrong type or value reference"); return ERROR; }
        char c = VARS[vr[j]].causality;
        if (set && !(c == 'i' || c == 'T' || (c == 'p' && m->state != STEP))) {
            err(m, "variable cannot be set in this state"); return ERROR;
        }
        char *p = (char *)m + VARS[vr[j]].off;
        switch (type) {
        case R: if (set) *(double *)p = ((const double *)values)[j]; else ((double *)values)[j] = *(double *)p; break;
        case I:
            if (set && vr[j] == 9 && (((const int32_t *)values)[j] < 1 || ((const int32_t *)values)[j] > 3)) {
                err(m, "e_in must be an item of Mode"); return ERROR;
            }
            if (set) *(int32_t *)p = ((const int32_t *)values)[j]; else ((int32_t *)values)[j] = *(int32_t *)p;
            break;
        case B: if (set) *(int *)p = ((const int *)values)[j] != 0; else ((int *)values)[j] = *(int *)p; break;
        default:
            if (set) {
                const char *s = ((const char *const *)values)[j];
                if (!s || strlen(s) >= 256) { err(m, "bad string"); return ERROR; }
                strcpy(p, s);
            } else ((const char **)values)[j] = p;
        }
    }
    if (set) calc(m);
    return OK;
}
EXPORT int fmi2GetReal(void *c, const unsigned vr[], size_t n, double v[]) { return io(c, R, vr, n, v, false); }
EXPORT int fmi2SetReal(void *c, const unsigned vr[], size_t n, const double v[]) {
    return io(c, R, vr, n, (void *)v, true);
}
EXPORT int fmi2GetInteger(void *c, const unsigned vr[], size_t n, int v[]) { return io(c, I, vr, n, v, false); }
EXPORT int fmi2SetInteger(void *c, const unsigned vr[], size_t n, const int v[]) {
    return io(c, I, vr, n, (void *)v, true);
}
EXPORT int fmi2GetBoolean(void *c, const unsigned vr[], size_t n, int v[]) { return io(c, B, vr, n, v, false); }
EXPORT int fmi2SetBoolean(void *c, const unsigned vr[], size_t n, const int v[]) {
    return io(c, B, vr, n, (void *)v, true);
}
EXPORT int fmi2GetString(void *c, const unsigned vr[], size_t n, const char *v[]) {
    return io(c, S, vr, n, (void *)v, false);
}
EXPORT int fmi2SetString(void *c, const unsigned vr[], size_t n, const char *const v[]) {
    return io(c, S, vr, n, (void *)v, true);
}

EXPORT int fmi2DoStep(void *c, double t, double h, int noSet) {
    M *m = c; (void)noSet;
    if (m->state != STEP || m->terminated) { err(m, "doStep not allowed"); return ERROR; }
    double end = t + h, tol = 1e-9 * fmax(1.0, fabs(end));
    if (end > m->t_stop + tol) { end = m->t_stop; m->terminated = 1; }
    else if (fabs(end - m->t_stop) <= tol) m->terminated = 1;
    m->ticks += (int)floor(end / m->t_event + 1e-9) - (int)floor(t / m->t_event + 1e-9);
    m->time = end;
    calc(m);
    return m->terminated ? DISCARD : OK;
}
EXPORT int fmi2GetRealStatus(void *c, int kind, double *v) {
    if (kind != 2) return DISCARD;
    *v = ((M *)c)->time; return OK;
}
EXPORT int fmi2GetBooleanStatus(void *c, int kind, int *v) {
    if (kind != 3) return DISCARD;
    *v = ((M *)c)->terminated; return OK;
}

#define NONE(NAME) EXPORT int NAME(void) { return ERROR; }
NONE(fmi2GetFMUstate) NONE(fmi2SetFMUstate) NONE(fmi2FreeFMUstate) NONE(fmi2SerializedFMUstateSize)
NONE(fmi2SerializeFMUstate) NONE(fmi2DeSerializeFMUstate) NONE(fmi2GetDirectionalDerivative) NONE(fmi2EnterEventMode)
NONE(fmi2NewDiscreteStates) NONE(fmi2EnterContinuousTimeMode) NONE(fmi2CompletedIntegratorStep) NONE(fmi2SetTime)
NONE(fmi2SetContinuousStates) NONE(fmi2GetDerivatives) NONE(fmi2GetEventIndicators) NONE(fmi2GetContinuousStates)
NONE(fmi2GetNominalsOfContinuousStates) NONE(fmi2SetRealInputDerivatives) NONE(fmi2GetRealOutputDerivatives)
NONE(fmi2CancelStep) NONE(fmi2GetStatus) NONE(fmi2GetIntegerStatus) NONE(fmi2GetStringStatus)
