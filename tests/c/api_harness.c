/* Checks of the hand-written API (vscmg_api.c) on a generated model named vscmg: its error codes, that
 * a failed step leaves the state unchanged, and that two simulations interleaved step for step give
 * the same states as each run alone (no hidden shared state). Prints one "name: ok" line per check
 * and exits non-zero at the first failure. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "vscmg_api.h"
#include "vscmg.h"

#define CHECK(name, cond) \
    do { \
        if (!(cond)) { \
            printf("%s: FAILED (%s)\n", name, #cond); \
            return 1; \
        } \
        printf("%s: ok\n", name); \
    } while (0)

typedef struct {
    const vscmg_api_real *arg[VSCMG_WORK_ARG];
    vscmg_api_real *res[VSCMG_WORK_RES];
    vscmg_api_int iw[VSCMG_WORK_IW];
    vscmg_api_real w[VSCMG_WORK_W];
    vscmg_api_real dx[VSCMG_NX];
    vscmg_api_real x[VSCMG_NX], x_low[VSCMG_NX];
} memory;

static vscmg_api_work work_of(memory *m)
{
    vscmg_api_work w = VSCMG_API_WORK(m->arg, m->res, m->iw, m->w, m->dx);
    return w;
}

int main(void)
{
    const vscmg_api_model model = VSCMG_MODEL;
    static const vscmg_api_real x0[VSCMG_NX] = VSCMG_SCENARIO_X0;
    static const vscmg_api_real u[VSCMG_NU] = VSCMG_SCENARIO_U;
    const vscmg_api_real dt = VSCMG_SCENARIO_DT;
    memory ma, mb, mc;
    vscmg_api_sim a, b, c;
    vscmg_api_work short_work;
    vscmg_api_model wrong_precision = model;
    vscmg_api_real x_before[VSCMG_NX], x_other[VSCMG_NX];
    int k, rc;

    CHECK("null state", vscmg_api_init(&a, &model, NULL, NULL, NULL, x0, work_of(&ma)) == VSCMG_API_ERR_ARGUMENT);
    short_work = work_of(&ma);
    short_work.n_dx = VSCMG_NX - 1;
    CHECK("short work", vscmg_api_init(&a, &model, NULL, ma.x, ma.x_low, x0, short_work) == VSCMG_API_ERR_WORK);
    wrong_precision.is_float = !model.is_float;
    CHECK("precision", vscmg_api_init(&a, &wrong_precision, NULL, ma.x, ma.x_low, x0, work_of(&ma)) == VSCMG_API_ERR_PRECISION);
    CHECK("init", vscmg_api_init(&a, &model, NULL, ma.x, ma.x_low, x0, work_of(&ma)) == VSCMG_API_OK);
    CHECK("null command", vscmg_api_step(&a, NULL, dt) == VSCMG_API_ERR_ARGUMENT);

    /* a NaN in the state: the step fails and leaves the state as it was */
    ma.x[VSCMG_X_omega_BN_B] = NAN;
    memcpy(x_before, ma.x, sizeof x_before);
    rc = vscmg_api_step(&a, u, dt);
    CHECK("nonfinite step", rc == VSCMG_API_ERR_NONFINITE && a.steps == 0);
    CHECK("state unchanged", memcmp(x_before, ma.x, sizeof x_before) == 0);

    /* a and b from the same start, b's state perturbed; c runs alone like a: interleaving a and b
     * must give a exactly c's states */
    vscmg_api_init(&a, &model, NULL, ma.x, ma.x_low, x0, work_of(&ma));
    memcpy(x_other, x0, sizeof x_other);
    x_other[VSCMG_X_omega_BN_B] += 1e-3;
    vscmg_api_init(&b, &model, NULL, mb.x, mb.x_low, x_other, work_of(&mb));
    vscmg_api_init(&c, &model, NULL, mc.x, mc.x_low, x0, work_of(&mc));
    for (k = 0; k < 100; ++k) {
        if (vscmg_api_step(&a, u, dt) != VSCMG_API_OK || vscmg_api_step(&b, u, dt) != VSCMG_API_OK) {
            printf("interleaved: FAILED (step %d)\n", k);
            return 1;
        }
    }
    CHECK("alone", vscmg_api_run(&c, u, dt, 100) == VSCMG_API_OK && c.steps == 100);
    CHECK("reentrant", memcmp(ma.x, mc.x, sizeof ma.x) == 0 && memcmp(ma.x, mb.x, sizeof ma.x) != 0);
    CHECK("time", fabs(a.t - 100 * dt) < 1e-12 && a.steps == 100);

    /* one step through the API equals the generated rk4_step (x + rk4_increment): bit for bit, as
     * x_low starts at 0 (sigma_BN compared to 1e-15 all the same) */
    {
        vscmg_api_real x_next[VSCMG_NX];
        const vscmg_api_real *arg[vscmg_rk4_step_SZ_ARG];
        vscmg_api_real *res[vscmg_rk4_step_SZ_RES];
        vscmg_api_real rk4_w[vscmg_rk4_step_SZ_W + 1];
        vscmg_api_int rk4_iw[vscmg_rk4_step_SZ_IW + 1];
        int same = 1;
        arg[0] = x0;
        arg[1] = u;
        arg[2] = &dt;
        res[0] = x_next;
        vscmg_api_init(&a, &model, NULL, ma.x, ma.x_low, x0, work_of(&ma));
        CHECK("step", vscmg_api_step(&a, u, dt) == VSCMG_API_OK && vscmg_rk4_step(arg, res, rk4_iw, rk4_w, 0) == 0);
        for (k = 0; k < VSCMG_NX; ++k) {
            if (k >= VSCMG_X_sigma_BN && k < VSCMG_X_sigma_BN + 3) {
                same = same && fabs(ma.x[k] - x_next[k]) <= 1e-15 * fabs(x_next[k]);
            } else {
                same = same && ma.x[k] == x_next[k];
            }
        }
        CHECK("equals rk4_step", same);
    }
    CHECK("set state", vscmg_api_set_state(&a, x0) == VSCMG_API_OK && memcmp(ma.x, x0, sizeof ma.x) == 0
          && ma.x_low[0] == 0);
    return 0;
}
