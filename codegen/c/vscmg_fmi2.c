/* vscmg_fmi2.c: the FMI 2.0 interface (Model Exchange and Co-Simulation) of a generated vscmg model.
 *
 * Hand-written, the same for every model: `vscmg codegen SCENARIO.toml --fmu OUT.fmu` puts it in the
 * FMU's sources/ beside the generated <name>.c, <name>.h and vscmg_fmu_model.h, which binds it to
 * that model (sizes, value references, start values, the generated functions). docs/fmu.md
 * describes every variable and what each call does.
 *
 * Value references index one array of reals in the instance, r[FMU_NR]:
 *   [FMU_VR_X, +NX)      continuous states x (docs/notation.md)
 *   [FMU_VR_XDOT, +NX)   their derivatives xdot = xdot(x, condition(x, u))
 *   [FMU_VR_U, +NU)      open loop: the commanded torques [u_g, u_s] (inputs);
 *                        closed loop: the FSW chain's commands (outputs)
 *   [FMU_VR_E, +N_ENERGY) totOrbEnergy, totRotEnergy, totOrbAngMomPntN_N[3], totRotAngMomPntC_N[3] (at
 *                        FMU_E_<figure>: the energy layout)
 *   [FMU_VR_G, +9N+1)    gsHat_B, gtHat_B, ggHat_B (3 x N, column-major), manipulability
 *   [FMU_VR_DT]          the RK4 step of a Co-Simulation step [s]
 *   [FMU_VR_P, +NP)      the parameter vector (a --params vector build; NP = 0 when baked)
 *   closed loop only: [FMU_VR_TARGET, +3) sigma_RN (input), [FMU_VR_FSW, +FMU_N_FSW) what the chain
 *   computed (sigma_BR, torqueRequestBody, gimbalRates, wheelAccels, delta, W_s: outputs)
 *
 * No heap but the one block fmi2Instantiate asks of the environment's allocateMemory, no writable
 * static data: instances are independent. Every call checks its instance's phase and arguments and
 * returns fmi2Error (after a logged message) when it cannot do what is asked, in particular when a
 * state is not finite (NaN or inf): a step never returns NaN silently.
 */
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "vscmg_fmu_model.h"

#define FMU_MAX(a, b) ((a) > (b) ? (a) : (b))
#define FMU_NR_OUT_E FMU_N_ENERGY
#define FMU_NR_OUT_G (9 * FMU_N_DEVICES + 1)

typedef enum {
    PH_INSTANTIATED,  /* after fmi2Instantiate and fmi2Reset: start values */
    PH_INIT,          /* between fmi2EnterInitializationMode and fmi2ExitInitializationMode */
    PH_EVENT,         /* Model Exchange: event mode */
    PH_CONT,          /* Model Exchange: continuous-time mode */
    PH_STEP,          /* Co-Simulation: stepping */
    PH_TERMINATED,
    PH_ERROR          /* a call returned fmi2Error: only fmi2Get*, fmi2Reset, fmi2FreeInstance */
} phase_t;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[FMU_NAME_CHARS];
    fmi2Type type;
    phase_t phase;
    int logging;
    int stale_derivatives, stale_out;  /* 1: the derivatives / outputs in r are not those of the current x */
    double time, last_good_time;
    long long steps;            /* Co-Simulation: RK4 steps taken since initialisation */
    double r[FMU_NR];
    double x_log[FMU_NX];       /* <name>_rk4_run's sample */
    double u_applied[FMU_NU];
    const casadi_real *arg[FMU_SZ_ARG];
    casadi_real *res[FMU_SZ_RES];
    casadi_int iw[FMU_SZ_IW];
    casadi_real w[FMU_SZ_W];
#if FMU_CONTROL
    double x_dev[3 * FMU_N_DEVICES];  /* gamma, gammaDot, Omega one RK4 step before now (x0 at 0) */
    double z[3], z_next[3];           /* mrpFeedback's integral */
    long long calls;                  /* FSW calls made */
#endif
} instance;

static const double start_values[FMU_NR] = FMU_START;

/* ---- messages ----------------------------------------------------------------------------- */

static void say(instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char text[400];
    va_list ap;
    if (c == NULL || c->cb.logger == NULL || (status == fmi2OK && !c->logging)) {
        return;
    }
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", text);
}

static fmi2Status fail(instance *c, const char *fn, const char *what)
{
    say(c, fmi2Error, "logStatusError", "%s: %s", fn, what);
    if (c != NULL) {
        c->phase = PH_ERROR;
    }
    return fmi2Error;
}

static int allowed(instance *c, const char *fn, unsigned phases)
{
    if (c == NULL) {
        return 0;
    }
    if ((phases >> c->phase) & 1u) {
        return 1;
    }
    say(c, fmi2Error, "logStatusError", "%s: not allowed in this state of the instance (phase %d)", fn,
        (int) c->phase);
    if (c->phase != PH_ERROR) {
        c->phase = PH_ERROR;
    }
    return 0;
}

#define IN(p) (1u << (p))
#define ANY_BUT_ERROR (IN(PH_INSTANTIATED) | IN(PH_INIT) | IN(PH_EVENT) | IN(PH_CONT) | IN(PH_STEP) | IN(PH_TERMINATED))
#define ANY (ANY_BUT_ERROR | IN(PH_ERROR))

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static const double *params(const instance *c)
{
#if FMU_NP > 0
    return c->r + FMU_VR_P;
#else
    (void) c;
    return NULL;
#endif
}

/* ---- the model ---------------------------------------------------------------------------- */

static const double *commands(const instance *c)
{
    return c->r + FMU_VR_U;
}

/* xdot of the current state into r (the commands conditioned from it, as at the start of an RK4
 * step); 0, or -1 when the state or its derivative is not finite, -2 when a function fails. */
static int refresh_derivatives(instance *c)
{
    const double *x = c->r + FMU_VR_X;
    if (!c->stale_derivatives) {
        return 0;
    }
    if (!all_finite(x, FMU_NX)) {
        return -1;
    }
    c->arg[0] = x;
    c->arg[1] = commands(c);
    c->arg[2] = params(c);
    c->res[0] = c->u_applied;
    if (FMU_CONDITION(c->arg, c->res, c->iw, c->w, 0) != 0) {
        return -2;
    }
    c->arg[1] = c->u_applied;
    c->res[0] = c->r + FMU_VR_XDOT;
    if (FMU_XDOT(c->arg, c->res, c->iw, c->w, 0) != 0) {
        return -2;
    }
    if (!all_finite(c->r + FMU_VR_XDOT, FMU_NX)) {
        return -1;
    }
    c->stale_derivatives = 0;
    return 0;
}

/* The energy and momentum figures and the gimbal array of the current state into r. */
static int refresh_outputs(instance *c)
{
    const double *x = c->r + FMU_VR_X;
    double *e = c->r + FMU_VR_E, *g = c->r + FMU_VR_G;
    if (!c->stale_out) {
        return 0;
    }
    if (!all_finite(x, FMU_NX)) {
        return -1;
    }
    c->arg[0] = x;
    c->arg[1] = params(c);
    c->res[0] = e + FMU_E_totOrbEnergy;
    c->res[1] = e + FMU_E_totRotEnergy;
    c->res[2] = e + FMU_E_totOrbAngMomPntN_N;
    c->res[3] = e + FMU_E_totRotAngMomPntC_N;
    if (FMU_ENERGY(c->arg, c->res, c->iw, c->w, 0) != 0) {
        return -2;
    }
    c->res[0] = g;
    c->res[1] = g + 3 * FMU_N_DEVICES;
    c->res[2] = g + 6 * FMU_N_DEVICES;
    c->res[3] = g + 9 * FMU_N_DEVICES;
    if (FMU_GIMBAL(c->arg, c->res, c->iw, c->w, 0) != 0) {
        return -2;
    }
    if (!all_finite(e, FMU_NR_OUT_E) || !all_finite(g, FMU_NR_OUT_G)) {
        return -1;
    }
    c->stale_out = 0;
    return 0;
}

static void state_changed(instance *c)
{
    c->stale_derivatives = 1;
    c->stale_out = 1;
}

static fmi2Status computed(instance *c, const char *fn, int rc)
{
    if (rc == -1) {
        return fail(c, fn, "the state is not finite (NaN or inf), or gives a derivative or an output that is not");
    }
    if (rc != 0) {
        return fail(c, fn, "a generated function failed");
    }
    return fmi2OK;
}

/* ---- the closed loop ---------------------------------------------------------------------- */
#if FMU_CONTROL

/* First RK4 step of the hold of FSW call k (docs/control.md, "Scheduling"). */
static long long call_start(long long k)
{
    long long m = FMU_CONTROL_STEPS_PER_FSW;
#if FMU_CONTROL_FSW_FIRST
    return k * m - 1 > 0 ? k * m - 1 : 0;
#else
    return k * m;
#endif
}

/* Every FSW call due at the current step: the navigation sample is the current state, the device
 * sample the state one step before (the current one with sampling = "synchronous"). */
static int fsw_calls_due(instance *c)
{
    const double *x = c->r + FMU_VR_X;
    double *f = c->r + FMU_VR_FSW;
    double dt_fb;
    int i;
    while (call_start(c->calls) <= c->steps) {
        dt_fb = c->calls >= 2 ? FMU_CONTROL_FSW_DT_CLOCK : 0.0;
#if FMU_CONTROL_SYNCHRONOUS
        c->arg[2] = x + FMU_X_GAMMA;
#else
        c->arg[2] = c->x_dev;
#endif
        c->arg[0] = x + FMU_X_SIGMA_BN;
        c->arg[1] = x + FMU_X_OMEGA_BN_B;
        c->arg[3] = c->arg[2] + FMU_N_DEVICES;
        c->arg[4] = c->arg[2] + 2 * FMU_N_DEVICES;
        c->arg[5] = c->z;
        c->arg[6] = &dt_fb;
        c->arg[7] = c->r + FMU_VR_TARGET;
        c->res[0] = c->z_next;
        c->res[1] = f;                             /* sigma_BR [3] */
        c->res[2] = f + 3;                         /* torqueRequestBody [3] */
        c->res[3] = c->r + FMU_VR_U;               /* u [2N] */
        c->res[4] = f + 6;                         /* gimbalRates [N] */
        c->res[5] = f + 6 + FMU_N_DEVICES;         /* wheelAccels [N] */
        c->res[6] = f + 6 + 2 * FMU_N_DEVICES;     /* delta [1] */
        c->res[7] = f + 7 + 2 * FMU_N_DEVICES;     /* W_s [N] */
        if (FMU_FSW_CHAIN(c->arg, c->res, c->iw, c->w, 0) != 0) {
            return -2;
        }
        if (!all_finite(c->r + FMU_VR_U, FMU_NU) || !all_finite(f, FMU_N_FSW) || !all_finite(c->z_next, 3)) {
            return -1;
        }
        for (i = 0; i < 3; ++i) {
            c->z[i] = c->z_next[i];
        }
        c->calls += 1;
        c->stale_derivatives = 1;
    }
    return 0;
}

/* The FSW call at time 0 on the current (initial) state and target, from a zero integral: what
 * fmi2ExitInitializationMode makes, and what fmi2GetReal reports of the commands in initialisation
 * mode (made again at each such call: a state or target set meanwhile counts). */
static int first_fsw_call(instance *c)
{
    if (!all_finite(c->r + FMU_VR_X, FMU_NX) || !all_finite(c->r + FMU_VR_TARGET, 3)) {
        return -1;
    }
    memcpy(c->x_dev, c->r + FMU_VR_X + FMU_X_GAMMA, sizeof c->x_dev);
    memset(c->z, 0, sizeof c->z);
    c->calls = 0;
    c->steps = 0;
    return fsw_calls_due(c);
}
#endif

/* n RK4 steps of dt with the model's own loop (the simulator's: commands conditioned once per step and
 * held, MRP switch after it, the increment added by plain addition), in runs of at most FMU_RUN_CHUNK
 * (the loop counts in long, 32 bits on some platforms). Returns the steps taken (fewer when the next
 * would make the state non-finite: x is then the state before it), -2 on a failure. */
#ifndef FMU_RUN_CHUNK
#define FMU_RUN_CHUNK 1000000000L
#endif
static long long rk4_steps(instance *c, double dt, long long n)
{
    long long total = 0;
    long chunk, done;
    while (n > 0) {
        chunk = n > FMU_RUN_CHUNK ? FMU_RUN_CHUNK : (long) n;
#if FMU_NP > 0
        done = FMU_RK4_RUN(c->r + FMU_VR_X, commands(c), params(c), dt, 1, chunk, c->x_log, NULL);
#else
        done = FMU_RK4_RUN(c->r + FMU_VR_X, commands(c), dt, 1, chunk, c->x_log, NULL);
#endif
        state_changed(c);
        if (done < 0) {
            return -2;
        }
        total += done;
        if (done < chunk) {
            break;
        }
        n -= chunk;
    }
    return total;
}

/* ---- start values, initialisation ---------------------------------------------------------- */

static void load_start_values(instance *c)
{
    memcpy(c->r, start_values, sizeof start_values);
    c->time = 0.0;
    c->last_good_time = 0.0;
    c->steps = 0;
    state_changed(c);
#if FMU_CONTROL
    memset(c->z, 0, sizeof c->z);
    c->calls = 0;
#endif
}

/* ---- common functions --------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component cc, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    instance *c = (instance *) cc;
    (void) categories;
    if (!allowed(c, "fmi2SetDebugLogging", ANY)) {
        return fmi2Error;
    }
    (void) nCategories;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    instance *c;
    size_t len;
    (void) fmuResourceLocation;
    (void) visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError",
                              "fmi2Instantiate: an instance needs a name");
        }
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, FMU_GUID) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: the GUID %s is not this FMU's (%s)", fmuGUID ? fmuGUID : "NULL",
                              FMU_GUID);
        }
        return NULL;
    }
#if FMU_CONTROL
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: this closed-loop FMU is Co-Simulation only");
        }
        return NULL;
    }
#endif
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        return NULL;
    }
    c = (instance *) functions->allocateMemory(1, sizeof(instance));
    if (c == NULL) {
        return NULL;
    }
    memset(c, 0, sizeof(instance));
    c->cb = *functions;
    len = strlen(instanceName);
    if (len >= sizeof c->name) {
        len = sizeof c->name - 1;
    }
    memcpy(c->name, instanceName, len);
    c->name[len] = '\0';
    c->type = fmuType;
    c->logging = loggingOn ? 1 : 0;
    c->phase = PH_INSTANTIATED;
    load_start_values(c);
    say(c, fmi2OK, "logAll", "fmi2Instantiate: %s (%s)", FMU_MODEL_NAME,
        fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return c;
}

void fmi2FreeInstance(fmi2Component cc)
{
    instance *c = (instance *) cc;
    fmi2CallbackFreeMemory release;
    if (c == NULL) {
        return;
    }
    release = c->cb.freeMemory;
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component cc, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance *c = (instance *) cc;
    (void) toleranceDefined;
    (void) tolerance;
    (void) stopTimeDefined;
    (void) stopTime;
    if (!allowed(c, "fmi2SetupExperiment", IN(PH_INSTANTIATED))) {
        return fmi2Error;
    }
    if (!isfinite(startTime)) {
        return fail(c, "fmi2SetupExperiment", "the start time is not finite");
    }
    c->time = startTime;
    c->last_good_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!allowed(c, "fmi2EnterInitializationMode", IN(PH_INSTANTIATED))) {
        return fmi2Error;
    }
    c->phase = PH_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!allowed(c, "fmi2ExitInitializationMode", IN(PH_INIT))) {
        return fmi2Error;
    }
    if (!all_finite(c->r + FMU_VR_X, FMU_NX)) {
        return fail(c, "fmi2ExitInitializationMode", "the initial state is not finite (NaN or inf)");
    }
    c->steps = 0;
#if FMU_CONTROL
    if (computed(c, "fmi2ExitInitializationMode", first_fsw_call(c)) != fmi2OK) {
        return fmi2Error;
    }
#endif
    c->phase = c->type == fmi2CoSimulation ? PH_STEP : PH_EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!allowed(c, "fmi2Terminate", IN(PH_EVENT) | IN(PH_CONT) | IN(PH_STEP))) {
        return fmi2Error;
    }
    c->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!allowed(c, "fmi2Reset", ANY)) {
        return fmi2Error;
    }
    load_start_values(c);
    c->phase = PH_INSTANTIATED;
    return fmi2OK;
}

/* ---- getting and setting values ------------------------------------------------------------ */

static int is_output(fmi2ValueReference v)
{
    return (v >= FMU_VR_E && v < FMU_VR_E + FMU_NR_OUT_E + FMU_NR_OUT_G)
#if FMU_CONTROL
        || (v >= FMU_VR_U && v < FMU_VR_U + FMU_NU) || (v >= FMU_VR_FSW && v < FMU_VR_FSW + FMU_N_FSW)
#endif
        ;
}

#if FMU_CONTROL
static int is_fsw_output(fmi2ValueReference v)
{
    return (v >= FMU_VR_U && v < FMU_VR_U + FMU_NU) || (v >= FMU_VR_FSW && v < FMU_VR_FSW + FMU_N_FSW);
}
#endif

fmi2Status fmi2GetReal(fmi2Component cc, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    instance *c = (instance *) cc;
    size_t i;
    int rc;
#if FMU_CONTROL
    int made = 0;
#endif
    if (!allowed(c, "fmi2GetReal", ANY & ~IN(PH_INSTANTIATED))) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return fail(c, "fmi2GetReal", "NULL value references or values");
    }
    for (i = 0; i < nvr; ++i) {
        fmi2ValueReference v = vr[i];
        if (v >= FMU_NR) {
            say(c, fmi2Error, "logStatusError", "fmi2GetReal: no variable has value reference %u", v);
            return fail(c, "fmi2GetReal", "unknown value reference");
        }
#if FMU_CONTROL
        if (c->phase == PH_INIT && !made && is_fsw_output(v)) {
            rc = first_fsw_call(c);   /* the chain's outputs at time 0, once per call */
            if (rc != 0) {
                return computed(c, "fmi2GetReal", rc);
            }
            made = 1;
        }
#endif
        if (v >= FMU_VR_XDOT && v < FMU_VR_XDOT + FMU_NX) {
            rc = refresh_derivatives(c);
            if (rc != 0) {
                return computed(c, "fmi2GetReal", rc);
            }
        } else if (v >= FMU_VR_E && v < FMU_VR_E + FMU_NR_OUT_E + FMU_NR_OUT_G) {
            rc = refresh_outputs(c);
            if (rc != 0) {
                return computed(c, "fmi2GetReal", rc);
            }
        } else if (v < FMU_VR_X + FMU_NX && !isfinite(c->r[v])) {
            return fail(c, "fmi2GetReal", "the state is not finite (NaN or inf)");
        }
        value[i] = c->r[v];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component cc, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    instance *c = (instance *) cc;
    size_t i;
    const unsigned before_init = IN(PH_INSTANTIATED) | IN(PH_INIT);
    if (!allowed(c, "fmi2SetReal", ANY_BUT_ERROR & ~IN(PH_TERMINATED))) {
        return fmi2Error;
    }
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        return fail(c, "fmi2SetReal", "NULL value references or values");
    }
    for (i = 0; i < nvr; ++i) {   /* everything checked before anything is set */
        fmi2ValueReference v = vr[i];
        unsigned when;
        if (v >= FMU_NR) {
            say(c, fmi2Error, "logStatusError", "fmi2SetReal: no variable has value reference %u", v);
            return fail(c, "fmi2SetReal", "unknown value reference");
        }
        if (!isfinite(value[i])) {
            say(c, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u: %g is not finite", v, value[i]);
            return fail(c, "fmi2SetReal", "a value is not finite (NaN or inf)");
        }
        if (v < FMU_VR_X + FMU_NX) {
            when = before_init;                      /* states: initial = "exact" */
#if !FMU_CONTROL
        } else if (v >= FMU_VR_U && v < FMU_VR_U + FMU_NU) {
            when = ANY_BUT_ERROR & ~IN(PH_TERMINATED);  /* inputs */
        } else if (v == FMU_VR_DT) {
            if (!(value[i] > 0)) {
                return fail(c, "fmi2SetReal", "dt must be positive");
            }
            when = before_init;                      /* fixed parameters */
#else
        } else if (v >= FMU_VR_TARGET && v < FMU_VR_TARGET + 3) {
            when = ANY_BUT_ERROR & ~IN(PH_TERMINATED);  /* the target attitude */
#endif
#if FMU_NP > 0
        } else if (v >= FMU_VR_P && v < FMU_VR_P + FMU_NP) {
            when = before_init;
#endif
        } else {
            say(c, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u is %s, which cannot be set", v,
                is_output(v) ? "an output" : "a derivative or a constant");
            return fail(c, "fmi2SetReal", "not a settable variable");
        }
        if (!((when >> c->phase) & 1u)) {
            say(c, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u cannot be set in phase %d", v,
                (int) c->phase);
            return fail(c, "fmi2SetReal", "not settable now (states and parameters: before initialisation only)");
        }
    }
    for (i = 0; i < nvr; ++i) {
        c->r[vr[i]] = value[i];
    }
    if (nvr > 0) {
        state_changed(c);
    }
    return fmi2OK;
}

static fmi2Status no_variables(instance *c, const char *fn, size_t nvr, unsigned phases)
{
    if (!allowed(c, fn, phases)) {
        return fmi2Error;
    }
    return nvr == 0 ? fmi2OK : fail(c, fn, "this FMU has no variables of that type");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2GetInteger", nvr, ANY);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2GetBoolean", nvr, ANY);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2GetString", nvr, ANY);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2SetInteger", nvr, ANY_BUT_ERROR);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2SetBoolean", nvr, ANY_BUT_ERROR);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void) vr;
    (void) value;
    return no_variables((instance *) c, "fmi2SetString", nvr, ANY_BUT_ERROR);
}

/* ---- what this FMU does not offer (canGetAndSetFMUstate, providesDirectionalDerivative: false) ---- */

static fmi2Status not_offered(fmi2Component cc, const char *fn)
{
    instance *c = (instance *) cc;
    if (c == NULL) {
        return fmi2Error;
    }
    return fail(c, fn, "not offered by this FMU (see its modelDescription.xml)");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void) s;
    return not_offered(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    (void) s;
    return not_offered(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void) s;
    return not_offered(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void) s;
    (void) size;
    return not_offered(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte data[], size_t size)
{
    (void) s;
    (void) data;
    (void) size;
    return not_offered(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte data[], size_t size, fmi2FMUstate *s)
{
    (void) s;
    (void) data;
    (void) size;
    return not_offered(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void) vUnknown_ref;
    (void) nUnknown;
    (void) vKnown_ref;
    (void) nKnown;
    (void) dvKnown;
    (void) dvUnknown;
    return not_offered(c, "fmi2GetDirectionalDerivative");
}

/* ---- Model Exchange ------------------------------------------------------------------------ */

static int me(instance *c, const char *fn)
{
    if (c != NULL && c->type != fmi2ModelExchange) {
        fail(c, fn, "a Model Exchange call on a Co-Simulation instance");
        return 0;
    }
    return c != NULL;
}

static double sigma_norm2(const instance *c)
{
    const double *s = c->r + FMU_VR_X + FMU_X_SIGMA_BN;
    return s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
}

/* Model Exchange's MRP switch is due: sigma_BN on or beyond the unit sphere (to FMU_SWITCH_TOL of
 * |sigma|^2: a solver's root finding stops on either side of it) and leaving it. Then the shadow set
 * is inside and entering, so the switch is never undone by the next event. 1 when due, 0 when not, -1
 * when the state or its derivative is not finite. */
#define FMU_SWITCH_TOL 1e-8
static int switch_due(instance *c)
{
    const double *s = c->r + FMU_VR_X + FMU_X_SIGMA_BN, *sd = c->r + FMU_VR_XDOT + FMU_X_SIGMA_BN;
    double s2 = sigma_norm2(c);
    int rc;
    if (!isfinite(s2)) {
        return -1;
    }
    if (s2 < 1.0 - FMU_SWITCH_TOL) {
        return 0;
    }
    rc = refresh_derivatives(c);
    if (rc != 0) {
        return rc == -1 ? -1 : -2;
    }
    return s[0] * sd[0] + s[1] * sd[1] + s[2] * sd[2] > 0 ? 1 : 0;
}

fmi2Status fmi2EnterEventMode(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!me(c, "fmi2EnterEventMode") || !allowed(c, "fmi2EnterEventMode", IN(PH_EVENT) | IN(PH_CONT))) {
        return fmi2Error;
    }
    c->phase = PH_EVENT;
    return fmi2OK;
}

/* sigma_BN to its shadow set, by the model's own mrp_switch (the map rk4_step takes after a step
 * beyond the unit sphere); 0, or -2 when the function fails. */
static int switch_to_shadow_set(instance *c)
{
    double *s = c->r + FMU_VR_X + FMU_X_SIGMA_BN, shadow[3];
    c->arg[0] = s;
    c->arg[1] = params(c);
    c->res[0] = shadow;
    if (FMU_MRP_SWITCH(c->arg, c->res, c->iw, c->w, 0) != 0) {
        return -2;
    }
    memcpy(s, shadow, sizeof shadow);
    state_changed(c);
    return 0;
}

/* The one event: the MRP switch to the shadow set -sigma / |sigma|^2 where sigma_BN leaves the unit
 * ball (the event indicator's root, or after an integrator step that went beyond it). */
fmi2Status fmi2NewDiscreteStates(fmi2Component cc, fmi2EventInfo *info)
{
    instance *c = (instance *) cc;
    int due;
    if (!me(c, "fmi2NewDiscreteStates") || !allowed(c, "fmi2NewDiscreteStates", IN(PH_EVENT))) {
        return fmi2Error;
    }
    if (info == NULL) {
        return fail(c, "fmi2NewDiscreteStates", "NULL event info");
    }
    memset(info, 0, sizeof *info);
    due = switch_due(c);
    if (due == 1) {
        due = switch_to_shadow_set(c);
        info->valuesOfContinuousStatesChanged = due == 0 ? fmi2True : fmi2False;
    }
    return due < 0 ? computed(c, "fmi2NewDiscreteStates", due) : fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component cc)
{
    instance *c = (instance *) cc;
    if (!me(c, "fmi2EnterContinuousTimeMode") || !allowed(c, "fmi2EnterContinuousTimeMode", IN(PH_EVENT))) {
        return fmi2Error;
    }
    c->phase = PH_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component cc, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    instance *c = (instance *) cc;
    int due;
    (void) noSetFMUStatePriorToCurrentPoint;
    if (!me(c, "fmi2CompletedIntegratorStep") || !allowed(c, "fmi2CompletedIntegratorStep", IN(PH_CONT))) {
        return fmi2Error;
    }
    if (enterEventMode == NULL || terminateSimulation == NULL) {
        return fail(c, "fmi2CompletedIntegratorStep", "NULL arguments");
    }
    if (!all_finite(c->r + FMU_VR_X, FMU_NX)) {
        return fail(c, "fmi2CompletedIntegratorStep", "the state is not finite (NaN or inf)");
    }
    due = switch_due(c);
    if (due < 0) {
        return computed(c, "fmi2CompletedIntegratorStep", due);
    }
    *enterEventMode = due ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component cc, fmi2Real time)
{
    instance *c = (instance *) cc;
    if (!me(c, "fmi2SetTime") || !allowed(c, "fmi2SetTime", IN(PH_EVENT) | IN(PH_CONT))) {
        return fmi2Error;
    }
    if (!isfinite(time)) {
        return fail(c, "fmi2SetTime", "the time is not finite");
    }
    c->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component cc, const fmi2Real x[], size_t nx)
{
    instance *c = (instance *) cc;
    if (!me(c, "fmi2SetContinuousStates")
        || !allowed(c, "fmi2SetContinuousStates", IN(PH_EVENT) | IN(PH_CONT))) {
        return fmi2Error;
    }
    if (x == NULL || nx != FMU_NX) {
        return fail(c, "fmi2SetContinuousStates", "x must hold the FMU's number of states");
    }
    if (!all_finite(x, FMU_NX)) {
        return fail(c, "fmi2SetContinuousStates", "the state is not finite (NaN or inf)");
    }
    memcpy(c->r + FMU_VR_X, x, FMU_NX * sizeof(double));
    state_changed(c);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component cc, fmi2Real derivatives[], size_t nx)
{
    instance *c = (instance *) cc;
    int rc;
    if (!me(c, "fmi2GetDerivatives")
        || !allowed(c, "fmi2GetDerivatives", IN(PH_INIT) | IN(PH_EVENT) | IN(PH_CONT) | IN(PH_TERMINATED) | IN(PH_ERROR))) {
        return fmi2Error;
    }
    if (derivatives == NULL || nx != FMU_NX) {
        return fail(c, "fmi2GetDerivatives", "derivatives must hold the FMU's number of states");
    }
    rc = refresh_derivatives(c);
    if (rc != 0) {
        return computed(c, "fmi2GetDerivatives", rc);
    }
    memcpy(derivatives, c->r + FMU_VR_XDOT, FMU_NX * sizeof(double));
    return fmi2OK;
}

/* The one event indicator, 1 - |sigma_BN|^2: it crosses zero (downwards) where the attitude leaves the
 * unit ball, so that a solver with root finding stops there and the event switches to the shadow set. */
fmi2Status fmi2GetEventIndicators(fmi2Component cc, fmi2Real eventIndicators[], size_t ni)
{
    instance *c = (instance *) cc;
    double s2;
    if (!me(c, "fmi2GetEventIndicators")
        || !allowed(c, "fmi2GetEventIndicators", IN(PH_INIT) | IN(PH_EVENT) | IN(PH_CONT) | IN(PH_TERMINATED) | IN(PH_ERROR))) {
        return fmi2Error;
    }
    if (eventIndicators == NULL || ni != 1) {
        return fail(c, "fmi2GetEventIndicators", "this FMU has one event indicator");
    }
    s2 = sigma_norm2(c);
    if (!isfinite(s2)) {
        return fail(c, "fmi2GetEventIndicators", "the state is not finite (NaN or inf)");
    }
    eventIndicators[0] = 1.0 - s2;
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component cc, fmi2Real x[], size_t nx)
{
    instance *c = (instance *) cc;
    if (!me(c, "fmi2GetContinuousStates") || !allowed(c, "fmi2GetContinuousStates", ANY & ~IN(PH_INSTANTIATED))) {
        return fmi2Error;
    }
    if (x == NULL || nx != FMU_NX) {
        return fail(c, "fmi2GetContinuousStates", "x must hold the FMU's number of states");
    }
    memcpy(x, c->r + FMU_VR_X, FMU_NX * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component cc, fmi2Real x_nominal[], size_t nx)
{
    instance *c = (instance *) cc;
    size_t i;
    if (!me(c, "fmi2GetNominalsOfContinuousStates")
        || !allowed(c, "fmi2GetNominalsOfContinuousStates", ANY & ~IN(PH_INSTANTIATED))) {
        return fmi2Error;
    }
    if (x_nominal == NULL || nx != FMU_NX) {
        return fail(c, "fmi2GetNominalsOfContinuousStates", "x_nominal must hold the FMU's number of states");
    }
    for (i = 0; i < nx; ++i) {
        x_nominal[i] = 1.0;
    }
    return fmi2OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------------- */

static int cs(instance *c, const char *fn)
{
    if (c != NULL && c->type != fmi2CoSimulation) {
        fail(c, fn, "a Co-Simulation call on a Model Exchange instance");
        return 0;
    }
    return c != NULL;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void) vr;
    (void) order;
    (void) value;
    return nvr == 0 ? fmi2OK : not_offered(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void) vr;
    (void) order;
    (void) value;
    return nvr == 0 ? fmi2OK : not_offered(c, "fmi2GetRealOutputDerivatives");
}

/* One communication step of h seconds: RK4 steps of dt (the parameter) when h is a whole number of
 * them (to 1e-9 of a step), else ceil(h / dt) equal steps of h / n (open loop only). */
fmi2Status fmi2DoStep(fmi2Component cc, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance *c = (instance *) cc;
    double h = communicationStepSize, dt, step, ratio;
    long long n, done;
    char text[200];
    (void) noSetFMUStatePriorToCurrentPoint;
    if (!cs(c, "fmi2DoStep") || !allowed(c, "fmi2DoStep", IN(PH_STEP))) {
        return fmi2Error;
    }
    if (!isfinite(h) || !(h > 0) || !isfinite(currentCommunicationPoint)) {
        return fail(c, "fmi2DoStep", "the communication step must be positive and finite");
    }
    if (fabs(currentCommunicationPoint - c->time) > 1e-9 * FMU_MAX(fabs(c->time), h)) {
        snprintf(text, sizeof text, "the communication point %.17g is not the FMU's time %.17g",
                 currentCommunicationPoint, c->time);
        return fail(c, "fmi2DoStep", text);
    }
    dt = c->r[FMU_VR_DT];
    ratio = h / dt;
    if (ratio > 1e15) {
        return fail(c, "fmi2DoStep", "the communication step is more than 1e15 RK4 steps");
    }
    n = (long long) floor(ratio + 0.5);
    if (n >= 1 && fabs((double) n * dt - h) <= 1e-9 * dt) {
        step = dt;
    } else {
#if FMU_CONTROL
        snprintf(text, sizeof text, "the closed loop steps by whole RK4 steps of %.17g s; %.17g s is not", dt, h);
        return fail(c, "fmi2DoStep", text);
#else
        n = (long long) ceil(ratio - 1e-9);
        if (n < 1) {
            n = 1;
        }
        step = h / (double) n;
#endif
    }
#if FMU_CONTROL
    done = 0;
    while (done < n) {
        /* the RK4 steps until the next FSW call (at least one: the calls due now are made) or the end
         * of this communication step; x_dev is the state one step before the run's end */
        long long run = call_start(c->calls) - c->steps, got, last;
        int rc;
        if (run > n - done) {
            run = n - done;
        }
        got = rk4_steps(c, step, run - 1);
        if (got == run - 1) {
            memcpy(c->x_dev, c->r + FMU_VR_X + FMU_X_GAMMA, sizeof c->x_dev);
            last = rk4_steps(c, step, 1);
            got = last < 0 ? last : got + last;
        }
        if (got < 0) {
            return fail(c, "fmi2DoStep", "a generated function failed");
        }
        done += got;
        c->steps += got;
        if (got < run) {
            break;
        }
        rc = fsw_calls_due(c);
        if (rc != 0) {
            c->time = currentCommunicationPoint + (double) done * step;
            c->last_good_time = c->time;
            return computed(c, "fmi2DoStep", rc);
        }
    }
#else
    done = rk4_steps(c, step, n);
    if (done < 0) {
        return fail(c, "fmi2DoStep", "a generated function failed");
    }
    c->steps += done;
#endif
    if (done < n) {
        c->time = currentCommunicationPoint + (double) done * step;
        c->last_good_time = c->time;
        snprintf(text, sizeof text, "the state would not be finite (NaN or inf) after RK4 step %lld (t = %.9g s); "
                 "it is left at the state before that step", c->steps + 1, c->time + step);
        return fail(c, "fmi2DoStep", text);
    }
    c->time = currentCommunicationPoint + h;
    c->last_good_time = c->time;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return not_offered(c, "fmi2CancelStep");
}

fmi2Status fmi2GetStatus(fmi2Component cc, const fmi2StatusKind s, fmi2Status *value)
{
    instance *c = (instance *) cc;
    if (!cs(c, "fmi2GetStatus") || !allowed(c, "fmi2GetStatus", ANY)) {
        return fmi2Error;
    }
    if (value == NULL || s != fmi2DoStepStatus) {
        return fmi2Discard;
    }
    *value = c->phase == PH_ERROR ? fmi2Error : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component cc, const fmi2StatusKind s, fmi2Real *value)
{
    instance *c = (instance *) cc;
    if (!cs(c, "fmi2GetRealStatus") || !allowed(c, "fmi2GetRealStatus", ANY)) {
        return fmi2Error;
    }
    if (value == NULL || s != fmi2LastSuccessfulTime) {
        return fmi2Discard;
    }
    *value = c->last_good_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component cc, const fmi2StatusKind s, fmi2Integer *value)
{
    instance *c = (instance *) cc;
    (void) s;
    (void) value;
    if (!cs(c, "fmi2GetIntegerStatus") || !allowed(c, "fmi2GetIntegerStatus", ANY)) {
        return fmi2Error;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component cc, const fmi2StatusKind s, fmi2Boolean *value)
{
    instance *c = (instance *) cc;
    if (!cs(c, "fmi2GetBooleanStatus") || !allowed(c, "fmi2GetBooleanStatus", ANY)) {
        return fmi2Error;
    }
    if (value == NULL || s != fmi2Terminated) {
        return fmi2Discard;
    }
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component cc, const fmi2StatusKind s, fmi2String *value)
{
    instance *c = (instance *) cc;
    (void) s;
    (void) value;
    if (!cs(c, "fmi2GetStringStatus") || !allowed(c, "fmi2GetStringStatus", ANY)) {
        return fmi2Error;
    }
    return fmi2Discard;
}
