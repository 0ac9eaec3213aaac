/* anytype, FMI 3.0 co-simulation: every type, arrays, time events (event
 * mode), terminate. Hand-written for the master's tests (see README.md). */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3PlatformTypes.h"

#define EXPORT __attribute__((visibility("default")))
typedef void (*Logger)(void *env, int status, const char *category, const char *message);
enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3 };
enum { INSTANTIATED, CONFIGURATION, INITIALIZATION, STEP, EVENT, TERMINATED };
typedef enum { F32, F64, I8, U8, I16, U16, I32, U32, I64, U64, BOOL, STR, BIN, ENUM } Type;

typedef struct {
    double time;
    float f32_in, f32_out;
    double f64_in, f64_out;
    int8_t i8_in, i8_out;
    uint8_t u8_in, u8_out;
    int16_t i16_in, i16_out;
    uint16_t u16_in, u16_out;
    int32_t i32_in, i32_out;
    uint32_t u32_in, u32_out;
    int64_t i64_in, i64_out;
    uint64_t u64_in, u64_out;
    bool b_in, b_out;
    char s_in[256], s_out[256];
    uint8_t bin_in[64], bin_out[64];
    size_t bin_in_n, bin_out_n;
    int64_t e_in, e_out;
    uint64_t n;
    double u[4], y[4];
    int32_t ia[2];
    int32_t k;
    double kt, kt_out;
    int32_t ticks, pending;
    double t_event, t_stop;
    int state;
    bool event_mode;
    Logger log;
    void *env;
} M;

typedef struct { Type type; size_t off; char causality; } Var; /* i input, o output, p parameter, s structural, t time */
#define V(T, F, C) {T, offsetof(M, F), C}
static const Var VARS[] = {
    V(F64, time, 't'), V(F32, f32_in, 'i'), V(F32, f32_out, 'o'), V(F64, f64_in, 'i'), V(F64, f64_out, 'o'),
    V(I8, i8_in, 'i'), V(I8, i8_out, 'o'), V(U8, u8_in, 'i'), V(U8, u8_out, 'o'), V(I16, i16_in, 'i'),
    V(I16, i16_out, 'o'), V(U16, u16_in, 'i'), V(U16, u16_out, 'o'), V(I32, i32_in, 'i'), V(I32, i32_out, 'o'),
    V(U32, u32_in, 'i'), V(U32, u32_out, 'o'), V(I64, i64_in, 'i'), V(I64, i64_out, 'o'), V(U64, u64_in, 'i'),
    V(U64, u64_out, 'o'), V(BOOL, b_in, 'i'), V(BOOL, b_out, 'o'), V(STR, s_in, 'i'), V(STR, s_out, 'o'),
    V(BIN, bin_in, 'i'), V(BIN, bin_out, 'o'), V(ENUM, e_in, 'i'), V(ENUM, e_out, 'o'), V(U64, n, 's'),
    V(F64, u, 'i'), V(F64, y, 'o'), V(I32, ia, 'o'), V(I32, k, 'p'), V(F64, kt, 'T'), V(F64, kt_out, 'o'),
    V(I32, ticks, 'o'), V(F64, t_event, 'p'), V(F64, t_stop, 'p'),
};
#define NVARS (sizeof VARS / sizeof VARS[0])
static const size_t SIZE[] = {4, 8, 1, 1, 2, 2, 4, 4, 8, 8, 1, sizeof(char *), 0, 8};

static void logf_(M *m, const char *msg) { if (m->log) m->log(m->env, ERROR, "logStatusError", msg); }

static size_t count(const M *m, unsigned vr) {
    if (vr == 30 || vr == 31) return (size_t)m->n;
    if (vr == 32) return 2;
    return 1;
}

static void calc(M *m) {
    m->f32_out = m->f32_in * 2.0f;
    m->f64_out = m->f64_in + m->time;
    m->i8_out = m->i8_in; m->u8_out = m->u8_in; m->i16_out = m->i16_in; m->u16_out = m->u16_in;
    m->i32_out = m->i32_in; m->u32_out = m->u32_in; m->i64_out = m->i64_in; m->u64_out = m->u64_in;
    m->b_out = !m->b_in;
    memcpy(m->s_out, m->s_in, sizeof m->s_in);
    memcpy(m->bin_out, m->bin_in, sizeof m->bin_in);
    m->bin_out_n = m->bin_in_n;
    m->e_out = m->e_in;
    for (size_t i = 0; i < m->n; i++) m->y[i] = 10.0 * m->u[i];
    m->ia[0] = m->i32_in;
    m->ia[1] = m->i32_in + 1;
    m->kt_out = m->kt;
}

static void defaults(M *m) {
    Logger log = m->log; void *env = m->env; bool em = m->event_mode;
    memset(m, 0, sizeof *m);
    m->log = log; m->env = env; m->event_mode = em;
    m->f32_in = 0.5f; m->f64_in = 1.25; m->i8_in = -3; m->u8_in = 250; m->i16_in = -30000; m->u16_in = 65000;
    m->i32_in = -2000000000; m->u32_in = 4000000000u; m->i64_in = -9000000000000000000LL;
    m->u64_in = 18000000000000000000ULL; m->b_in = false; strcpy(m->s_in, "abc");
    m->bin_in[0] = 1; m->bin_in[1] = 2; m->bin_in[2] = 0xff; m->bin_in_n = 3; m->e_in = 2; m->n = 3;
    m->u[0] = 1; m->u[1] = 2; m->u[2] = 3; m->u[3] = 0; m->k = 1; m->kt = 0.5; m->t_event = 0.5; m->t_stop = 1e300;
    m->state = INSTANTIATED;
    calc(m);
}

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT int fmi3SetDebugLogging(void *i, bool on, size_t n, const char *const c[]) {
    (void)i; (void)on; (void)n; (void)c; return OK;
}

EXPORT void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res, bool visible,
                                         bool logging, bool eventModeUsed, bool earlyReturnAllowed,
                                         const unsigned *req, size_t nreq, void *env, Logger log, void *iu) {
    (void)name; (void)res; (void)visible; (void)logging; (void)earlyReturnAllowed; (void)req; (void)nreq; (void)iu;
    if (!token || strcmp(token, "{8c4e810f-3df3-4a00-8276-176fa3c05b6e}") != 0) return NULL;
    M *m = calloc(1, sizeof(M));
    if (!m) return NULL;
    m->log = log; m->env = env; m->event_mode = eventModeUsed;
    defaults(m);
    return m;
}
EXPORT void fmi3FreeInstance(void *i) { free(i); }
EXPORT int fmi3Reset(void *i) { defaults((M *)i); return OK; }
EXPORT int fmi3EnterConfigurationMode(void *i) {
    M *m = i; if (m->state != INSTANTIATED) return ERROR; m->state = CONFIGURATION; return OK;
}
EXPORT int fmi3ExitConfigurationMode(void *i) {
    M *m = i; if (m->state != CONFIGURATION) return ERROR; m->state = INSTANTIATED; calc(m); return OK;
}
EXPORT int fmi3EnterInitializationMode(void *i, bool tolDef, double tol, double start, bool stopDef, double stop) {
    M *m = i; (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (m->state != INSTANTIATED) return ERROR;
    m->time = start; m->state = INITIALIZATION; calc(m); return OK;
}
EXPORT int fmi3ExitInitializationMode(void *i) {
    M *m = i; if (m->state != INITIALIZATION) return ERROR;
    m->state = m->event_mode ? EVENT : STEP; calc(m); return OK;
}
EXPORT int fmi3EnterEventMode(void *i) { M *m = i; if (m->state != STEP) return ERROR; m->state = EVENT; return OK; }
EXPORT int fmi3EnterStepMode(void *i) { M *m = i; if (m->state != EVENT) return ERROR; m->state = STEP; return OK; }
EXPORT int fmi3UpdateDiscreteStates(void *i, bool *needUpdate, bool *terminate, bool *nominals, bool *values,
                                    bool *nextDefined, double *next) {
    M *m = i;
    if (m->state != EVENT) return ERROR;
    m->ticks += m->pending;
    *values = m->pending != 0;
    m->pending = 0;
    *needUpdate = false; *terminate = false; *nominals = false; *nextDefined = false; *next = 0;
    calc(m);
    return OK;
}
EXPORT int fmi3Terminate(void *i) { ((M *)i)->state = TERMINATED; return OK; }

/* May variable vr be set now? Inputs and tunable parameters always (after
 * initialisation too), fixed parameters before initialisation ends,
 * the structural parameter in configuration mode only. */
static int settable(M *m, unsigned vr) {
    char c = VARS[vr].causality;
    if (c == 'i' || c == 'T') return m->state != CONFIGURATION;
    if (c == 'p') return m->state == INSTANTIATED || m->state == INITIALIZATION;
    if (c == 's') return m->state == CONFIGURATION;
    return 0;
}

static int io(M *m, Type type, const unsigned vr[], size_t nvr, void *values, size_t nValues, bool set,
                  size_t *sizes) {
    size_t k = 0;
    for (size_t j = 0; j < nvr; j++) {
        if (vr[j] >= NVARS || VARS[vr[j]].type != type) { logf_(m, "wrong type or value reference"); return ERROR; }
        if (set && !settable(m, vr[j])) { logf_(m, "variable cannot be set in this state"); return ERROR; }
        size_t n = count(m, vr[j]);
        if (k + n > nValues) { logf_(m, "nValues too small"); return ERROR; }
        char *p = (char *)m + VARS[vr[j]].off;
        for (size_t e = 0; e < n; e++, k++) {
            if (type == STR) {
                if (set) {
                    const char *s = ((const char *const *)values)[k];
                    if (!s || strlen(s) >= 256) { logf_(m, "string too long"); return ERROR; }
                    strcpy(p, s);
                } else ((const char **)values)[k] = p;
            } else if (type == BIN) {
                size_t *len = vr[j] == 25 ? &m->bin_in_n : &m->bin_out_n;
                if (set) {
                    if (sizes[k] > 64) { logf_(m, "binary too long"); return ERROR; }
                    memcpy(p, ((const uint8_t *const *)values)[k], sizes[k]);
                    *len = sizes[k];
                } else { ((const uint8_t **)values)[k] = (const uint8_t *)p; sizes[k] = *len; }
            } else if (set) {
                if (vr[j] == 29) {
                    uint64_t v = ((const uint64_t *)values)[k];
                    if (v < 1 || v > 4) { logf_(m, "n must be 1 to 4"); return ERROR; }
                }
                if (vr[j] == 27) {
                    int64_t v = ((const int64_t *)values)[k];
                    if (v < 1 || v > 3) { logf_(m, "e_in must be an item of Mode"); return ERROR; }
                }
                memcpy(p + e * SIZE[type], (const char *)values + k * SIZE[type], SIZE[type]);
            } else memcpy((char *)values + k * SIZE[type], p + e * SIZE[type], SIZE[type]);
        }
    }
    if (k != nValues) { logf_(m, "nValues does not match"); return ERROR; }
    if (set) calc(m);
    return OK;
}

#define GETSET(NAME, CT, T)                                                                              \
    EXPORT int fmi3Get##NAME(void *i, const unsigned vr[], size_t nvr, CT values[], size_t nValues) {     \
        return io(i, T, vr, nvr, (void *)values, nValues, false, NULL);                              \
    }                                                                                                    \
    EXPORT int fmi3Set##NAME(void *i, const unsigned vr[], size_t nvr, const CT values[], size_t nValues) { \
        return io(i, T, vr, nvr, (void *)values, nValues, true, NULL);                               \
    }
GETSET(Float32, float, F32)
GETSET(Float64, double, F64)
GETSET(Int8, int8_t, I8)
GETSET(UInt8, uint8_t, U8)
GETSET(Int16, int16_t, I16)
GETSET(UInt16, uint16_t, U16)
GETSET(Int32, int32_t, I32)
GETSET(UInt32, uint32_t, U32)
GETSET(UInt64, uint64_t, U64)
GETSET(Boolean, bool, BOOL)
GETSET(String, fmi3String, STR)

/* Int64 carries Int64 variables and Enumerations */
EXPORT int fmi3GetInt64(void *i, const unsigned vr[], size_t nvr, int64_t values[], size_t nValues) {
    Type t = nvr && vr[0] < NVARS && VARS[vr[0]].type == ENUM ? ENUM : I64;
    return io(i, t, vr, nvr, values, nValues, false, NULL);
}
EXPORT int fmi3SetInt64(void *i, const unsigned vr[], size_t nvr, const int64_t values[], size_t nValues) {
    Type t = nvr && vr[0] < NVARS && VARS[vr[0]].type == ENUM ? ENUM : I64;
    return io(i, t, vr, nvr, (void *)values, nValues, true, NULL);
}
EXPORT int fmi3GetBinary(void *i, const unsigned vr[], size_t nvr, size_t sizes[], fmi3Binary values[],
                         size_t nValues) {
    return io(i, BIN, vr, nvr, (void *)values, nValues, false, sizes);
}
EXPORT int fmi3SetBinary(void *i, const unsigned vr[], size_t nvr, const size_t sizes[], const fmi3Binary values[],
                         size_t nValues) {
    return io(i, BIN, vr, nvr, (void *)values, nValues, true, (size_t *)sizes);
}

EXPORT int fmi3DoStep(void *i, double t, double h, bool noSet, bool *eventNeeded, bool *terminate, bool *early,
                      double *last) {
    M *m = i; (void)noSet;
    if (m->state != STEP) { logf_(m, "doStep outside step mode"); return ERROR; }
    if (fabs(t - m->time) > 1e-9 * fmax(1.0, fabs(t))) { logf_(m, "wrong communication point"); return ERROR; }
    double end = t + h, tol = 1e-9 * fmax(1.0, fabs(end));
    *terminate = false;
    if (end > m->t_stop + tol) { end = m->t_stop; *terminate = true; }
    else if (fabs(end - m->t_stop) <= tol) *terminate = true;
    /* time events k * t_event in (t, end] */
    int before = (int)floor(t / m->t_event + 1e-9), after = (int)floor(end / m->t_event + 1e-9);
    int events = after - before;
    m->time = end;
    if (m->event_mode) m->pending += events;
    else m->ticks += events;
    *eventNeeded = m->event_mode && events > 0;
    *early = false;
    *last = m->time;
    calc(m);
    return OK;
}

/* Everything else: not offered (a master calling it gets an error). */
#define NONE(NAME) EXPORT int NAME(void) { return ERROR; }
NONE(fmi3GetClock) NONE(fmi3SetClock) NONE(fmi3GetNumberOfVariableDependencies) NONE(fmi3GetVariableDependencies)
NONE(fmi3GetFMUState) NONE(fmi3SetFMUState) NONE(fmi3FreeFMUState) NONE(fmi3SerializedFMUStateSize)
NONE(fmi3SerializeFMUState) NONE(fmi3DeserializeFMUState) NONE(fmi3GetDirectionalDerivative)
NONE(fmi3GetAdjointDerivative) NONE(fmi3GetIntervalDecimal) NONE(fmi3GetIntervalFraction) NONE(fmi3GetShiftDecimal)
NONE(fmi3GetShiftFraction) NONE(fmi3SetIntervalDecimal) NONE(fmi3SetIntervalFraction) NONE(fmi3SetShiftDecimal)
NONE(fmi3SetShiftFraction) NONE(fmi3EvaluateDiscreteStates) NONE(fmi3EnterContinuousTimeMode)
NONE(fmi3CompletedIntegratorStep) NONE(fmi3SetTime) NONE(fmi3SetContinuousStates)
NONE(fmi3GetContinuousStateDerivatives) NONE(fmi3GetEventIndicators) NONE(fmi3GetContinuousStates)
NONE(fmi3GetNominalsOfContinuousStates) NONE(fmi3GetNumberOfEventIndicators) NONE(fmi3GetNumberOfContinuousStates)
NONE(fmi3GetOutputDerivatives) NONE(fmi3ActivateModelPartition)
EXPORT void *fmi3InstantiateModelExchange(void) { return NULL; }
EXPORT void *fmi3InstantiateScheduledExecution(void) { return NULL; }
