/* vscmg_harness.c: the program `vscmg codegen --target` builds to measure a generated model where it
 * runs (an ARM core in an emulator, or the host).
 *
 * harness_run(steps) integrates the scenario baked into the generated header (<NAME>_SCENARIO_*) for
 * `steps` steps with the C API, from its initial state, and leaves the final state in harness_x.
 * The emulator calls it directly (no C start-up code runs: nothing here needs it) and reads harness_x
 * from memory. main() runs the scenario's steps; with -DVSCMG_HARNESS_PRINT (the host build) it then
 * prints harness_x, one entry per line with 17 significant digits.
 *
 * Compile with -DMODEL=<name> -DMODEL_UC=<NAME> -DVSCMG_API_REAL=<double|float> and the generated
 * folder on the include path.
 */
#include "vscmg_api.h"

#ifndef MODEL
#define MODEL vscmg
#endif
#ifndef MODEL_UC
#define MODEL_UC VSCMG
#endif
#define STR_(s) #s
#define STR(s) STR_(s)
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define K(suffix) CAT(MODEL_UC, suffix)

#include STR(MODEL.h)

long harness_run(long steps);

vscmg_api_real harness_x[K(_NX)];

long harness_run(long steps)
{
    const vscmg_api_model model = K(_MODEL);
    static const vscmg_api_real x0[K(_NX)] = K(_SCENARIO_X0);
    static const vscmg_api_real u[K(_NU)] = K(_SCENARIO_U);
#if K(_NP) > 0
    static const vscmg_api_real p[K(_NP)] = K(_SCENARIO_P);
#else
    const vscmg_api_real *p = 0;
#endif
    const vscmg_api_real *arg[K(_WORK_ARG)];
    vscmg_api_real *res[K(_WORK_RES)];
    vscmg_api_int iw[K(_WORK_IW)];
    vscmg_api_real w[K(_WORK_W)], dx[K(_NX)], x_low[K(_NX)];
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_sim sim;
    int rc = vscmg_api_init(&sim, &model, p, harness_x, x_low, x0, work);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_run(&sim, u, K(_SCENARIO_DT), steps);
    }
    return rc;
}

#ifdef VSCMG_HARNESS_PRINT
#include <stdio.h>
#endif

int main(void)
{
    long rc = harness_run(K(_SCENARIO_STEPS));
#ifdef VSCMG_HARNESS_PRINT
    int i;
    if (rc != VSCMG_API_OK) {
        fprintf(stderr, "harness: %s\n", vscmg_api_strerror((int) rc));
        return 1;
    }
    for (i = 0; i < K(_NX); ++i) {
        printf("%.17g\n", (double) harness_x[i]);
    }
#endif
    return rc == VSCMG_API_OK ? 0 : 1;
}
