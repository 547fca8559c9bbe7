/* Time one RK4 step of a generated model, through the C API (vscmg_api_step) and the generated
 * function alone (<name>_rk4_step, x_next copied back), starting from the scenario baked into the
 * header. Prints one JSON object: the best (minimum) nanoseconds per step over the repeats.
 *
 *   cc -std=c99 -O2 -I GEN -DMODEL=vscmg -DMODEL_UC=VSCMG bench_step.c GEN/vscmg.c GEN/vscmg_api.c -lm
 *   ./a.out STEPS REPEATS
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "vscmg_api.h"
#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double) ts.tv_sec * 1e9 + (double) ts.tv_nsec;
}

int main(int argc, char **argv)
{
    const vscmg_api_model model = K(_MODEL);
    const vscmg_api_real *x0 = scenario.x0, *u = scenario.u, *p = SCENARIO_P;
    const vscmg_api_real dt = K(_SCENARIO_DT);
    const vscmg_api_real *arg[K(_WORK_ARG) + 4];
    vscmg_api_real *res[K(_WORK_RES) + 1];
    vscmg_api_int iw[K(_WORK_IW) + F(_rk4_step_SZ_IW)];
    vscmg_api_real w[K(_WORK_W) + F(_rk4_step_SZ_W)];
    vscmg_api_real dx[K(_NX)], x[K(_NX)], x_low[K(_NX)], xn[K(_NX)];
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_sim sim;
    long steps = argc > 1 ? atol(argv[1]) : 20000;
    int repeats = argc > 2 ? atoi(argv[2]) : 5;
    double best_api = 1e300, best_raw = 1e300, t0, t;
    long k;
    int r, i;

    for (r = 0; r < repeats; ++r) {
        if (vscmg_api_init(&sim, &model, p, x, x_low, x0, work) != VSCMG_API_OK) {
            return 1;
        }
        t0 = now_ns();
        if (vscmg_api_run(&sim, u, dt, steps) != VSCMG_API_OK) {
            return 2;
        }
        t = (now_ns() - t0) / (double) steps;
        best_api = t < best_api ? t : best_api;

        for (i = 0; i < K(_NX); ++i) {
            x[i] = x0[i];
        }
        arg[0] = x;
        arg[1] = u;
        arg[2] = &dt;
        arg[3] = p;
        res[0] = xn;
        t0 = now_ns();
        for (k = 0; k < steps; ++k) {
            F(_rk4_step)(arg, res, iw, w, 0);
            for (i = 0; i < K(_NX); ++i) {
                x[i] = xn[i];
            }
        }
        t = (now_ns() - t0) / (double) steps;
        best_raw = t < best_raw ? t : best_raw;
    }
    printf("{\"api_ns\": %.1f, \"rk4_step_ns\": %.1f, \"steps\": %ld, \"repeats\": %d, \"check\": %.17g}\n",
           best_api, best_raw, steps, repeats, (double) sim.x[model.x.sigma_BN] + (double) x[model.x.sigma_BN]);
    return 0;
}
