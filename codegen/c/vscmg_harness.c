/* vscmg_harness.c: the program `vscmg codegen --target` builds to measure a generated model where it
 * runs (an ARM core in an emulator, or the host).
 *
 * harness_run(steps) integrates the scenario baked into the generated header (<NAME>_SCENARIO_*) for
 * `steps` steps with the C API, from its initial state, and leaves the final state in harness_x;
 * harness_init() and harness_steps(n) do the same in parts. The emulator calls them directly (no C
 * start-up code runs: nothing here needs it; the static data below is zero-initialised or constant,
 * as the image's loaded segments hold it) and reads harness_x from memory. main() runs the scenario's steps; with -DVSCMG_HARNESS_PRINT (the host build) it then
 * prints harness_x, one entry per line with 17 significant digits.
 *
 * Compile with -DMODEL=<name> -DMODEL_UC=<NAME> -DVSCMG_API_REAL=<double|float> and the generated
 * folder on the include path.
 */
#include "vscmg_api.h"
#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */

long harness_init(void);
long harness_steps(long steps);
long harness_run(long steps);

/* The harness's own state (file scope: the emulator calls it step by step). The generated code and
 * the API keep none. */
vscmg_api_real harness_x[K(_NX)];
static vscmg_api_real x_low[K(_NX)], w[K(_WORK_W)], dx[K(_NX)];
static const vscmg_api_real *arg[K(_WORK_ARG)];
static vscmg_api_real *res[K(_WORK_RES)];
static vscmg_api_int iw[K(_WORK_IW)];
static vscmg_api_model model = K(_MODEL);
static vscmg_api_sim sim;

/* Start the scenario over: harness_x = scenario.x0. */
long harness_init(void)
{
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    return vscmg_api_init(&sim, &model, SCENARIO_P, harness_x, x_low, scenario.x0, work);
}

/* `steps` more steps of the scenario, one vscmg_api_step call each (the emulator measures that call). */
long harness_steps(long steps)
{
    long k;
    int rc;
    for (k = 0; k < steps; ++k) {
        rc = vscmg_api_step(&sim, scenario.u, K(_SCENARIO_DT));
        if (rc != VSCMG_API_OK) {
            return rc;
        }
    }
    return VSCMG_API_OK;
}

/* The scenario from its start, `steps` steps. */
long harness_run(long steps)
{
    long rc = harness_init();
    return rc == VSCMG_API_OK ? harness_steps(steps) : rc;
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
