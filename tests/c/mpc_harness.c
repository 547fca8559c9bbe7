/* Checks of the MPC's C API (vscmg_api_mpc.c) on a generated MPC named vscmg, and what its calls give:
 *
 * 1. its error codes: a step before the warm-up, work arrays too short, a non-finite state (refused,
 *    the plan unchanged); "name: ok" per check, exit 1 at the first failure;
 * 2. two memories interleaved call for call give the same torques and plans as one alone (no hidden
 *    shared state);
 * 3. the closed loop of CALLS calls (the generated model as the plant between them), printed for the
 *    test to redo in CasADi: "plan0 = " the warm-up's plan, then per call k "x k = " the sampled
 *    prediction state, "u k = ", "info k = " status mu infeasibility cost calls fallbacks, "plan k = "
 *    the plan kept (X, U, then Y), 17 significant digits;
 * 4. with a file named as its argument (NPLAN numbers: a plan's X, U, then Y, column-major), only the
 *    start from that plan (vscmg_api_mpc_init_plan): a non-finite plan refused with nothing changed,
 *    then the closed loop of CALLS calls from it, printed as in 3. ("x k", "u k", "info k", "plan k");
 *    with "null-y" after the file, the plan's Y is not given (Y = NULL) and the memory's multipliers,
 *    non-zero before (the warm-up's, with the exact Hessian), must be zero after;
 * 5. with "ground" as its argument, the start from the plan the generated code carries
 *    (VSCMG_MPC_INIT_GROUND_PLAN: `vscmg codegen` of a scenario whose [mpc] warm_start is a ground plan),
 *    the memory checked to hold the generated arrays, then the closed loop as in 4.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "vscmg_api.h"
#include "vscmg_api_mpc.h"
#include "vscmg.h"
#include "vscmg_mpc.h"

#ifndef CALLS
#define CALLS 4
#endif

#define CHECK(name, cond) \
    do { \
        if (!(cond)) { \
            printf("%s: FAILED (%s)\n", name, #cond); \
            return 1; \
        } \
        printf("%s: ok\n", name); \
    } while (0)

#define NPLAN ((VSCMG_MPC_NX + VSCMG_MPC_NY) * (VSCMG_MPC_N + 1) + VSCMG_MPC_NU * VSCMG_MPC_N)

typedef struct {
    vscmg_api_real reals[VSCMG_MPC_MEM], w[VSCMG_MPC_WORK_W];
    const vscmg_api_real *arg[VSCMG_MPC_WORK_ARG];
    vscmg_api_real *res[VSCMG_MPC_WORK_RES];
    vscmg_api_int iw[VSCMG_MPC_WORK_IW];
    vscmg_api_mpc_memory mem;
} mpc_storage;

static mpc_storage one, two;
static const vscmg_api_mpc mpc = VSCMG_MPC;

static int bind(mpc_storage *s)
{
    vscmg_api_work work = VSCMG_API_MPC_WORK(s->arg, s->res, s->iw, s->w);
    return vscmg_api_mpc_bind(&s->mem, &mpc, s->reals, VSCMG_MPC_MEM, work);
}

static void print_vec(const char *key, int k, const vscmg_api_real *v, int n)
{
    int i;
    if (k < 0) {
        printf("%s =", key);
    } else {
        printf("%s %d =", key, k);
    }
    for (i = 0; i < n; ++i) {
        printf(" %.17g", (double) v[i]);
    }
    printf("\n");
}

/* 4.: the closed loop from the plan in the file `path` */
/* One call of the closed loop, for the test to redo in CasADi: the sampled state, the torques, the info
 * and the plan kept (of memory one). */
static void print_call(int k, const vscmg_api_real *x, const vscmg_api_real *u, const vscmg_api_mpc_info *info)
{
    print_vec("x", k, x, VSCMG_MPC_NX);
    print_vec("u", k, u, VSCMG_MPC_NU);
    printf("info %d = %d %.17g %.17g %.17g %ld %ld\n", k, info->status, (double) info->mu,
           (double) info->infeasibility, (double) info->cost, info->calls, info->fallbacks);
    print_vec("plan", k, one.reals, NPLAN);
}

/* The closed loop of CALLS calls from memory one as it is (started from a plan), printed as in 3. */
static int loop_from_plan(void)
{
    static const vscmg_api_real x_model0[VSCMG_NX] = VSCMG_SCENARIO_X0;
    static const vscmg_api_model model = VSCMG_MODEL;
    static const vscmg_api_real *arg[VSCMG_WORK_ARG];
    static vscmg_api_real *res[VSCMG_WORK_RES];
    static vscmg_api_int iw[VSCMG_WORK_IW];
    static vscmg_api_real w[VSCMG_WORK_W], dx[VSCMG_NX], xm[VSCMG_NX], x_low[VSCMG_NX];
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_sim sim;
    vscmg_api_real x[VSCMG_MPC_NX], u[VSCMG_MPC_NU];
    vscmg_api_mpc_info info;
    int k, rc;
    rc = vscmg_api_init(&sim, &model, NULL, xm, x_low, x_model0, work);
    for (k = 0; rc == VSCMG_API_OK && k < CALLS; ++k) {
        rc = vscmg_api_mpc_sample(&mpc, sim.x, x);
        if (rc == VSCMG_API_OK) {
            rc = vscmg_api_mpc_step(&one.mem, x, u, &info);
        }
        if (rc != VSCMG_API_OK) {
            break;
        }
        print_call(k, x, u, &info);
        rc = vscmg_api_run(&sim, u, VSCMG_SCENARIO_DT, VSCMG_MPC_STEPS_PER_PERIOD);
    }
    CHECK("closed loop from the plan", rc == VSCMG_API_OK);
    return 0;
}

/* 5.: the closed loop from the ground plan the generated code carries */
static int from_ground_plan(void)
{
#if VSCMG_MPC_HAS_PLAN
    static const vscmg_api_real x_model0[VSCMG_NX] = VSCMG_SCENARIO_X0;
    vscmg_api_real x[VSCMG_MPC_NX];
    int i, same = 1;
    CHECK("bind", bind(&one) == VSCMG_API_OK);
    CHECK("sample", vscmg_api_mpc_sample(&mpc, x_model0, x) == VSCMG_API_OK);
    CHECK("init", vscmg_api_mpc_init(&one.mem, x) == VSCMG_API_OK); /* the warm-up's plan, replaced next */
    CHECK("init ground plan", VSCMG_MPC_INIT_GROUND_PLAN(&one.mem) == VSCMG_API_OK && one.mem.ready
                              && one.mem.calls == 0);
    for (i = 0; i < VSCMG_MPC_PLAN_X_SIZE; ++i) {
        same = same && one.mem.X[i] == vscmg_mpc_plan_X[i];
    }
    for (i = 0; i < VSCMG_MPC_PLAN_U_SIZE; ++i) {
        same = same && one.mem.U[i] == vscmg_mpc_plan_U[i];
    }
    for (i = 0; i < VSCMG_MPC_NY * (VSCMG_MPC_N + 1); ++i) {
        same = same && one.mem.Y[i] == 0; /* a plan from the ground has zero multipliers */
    }
    CHECK("the memory holds the ground plan", same && VSCMG_MPC_PLAN_Y_SIZE == VSCMG_MPC_NY * (VSCMG_MPC_N + 1));
    print_vec("ground plan", -1, one.reals, NPLAN);
    return loop_from_plan();
#else
    printf("ground plan: FAILED (the generated code carries none: VSCMG_MPC_HAS_PLAN undefined)\n");
    return 1;
#endif
}

/* 4.: the closed loop from the plan in the file `path` (null_y: its Y not given) */
static int from_plan(const char *path, int null_y)
{
    static const vscmg_api_real x_model0[VSCMG_NX] = VSCMG_SCENARIO_X0;
    static vscmg_api_real plan[NPLAN], bad[NPLAN], keep[NPLAN];
    const vscmg_api_real *X = plan, *U = plan + VSCMG_MPC_NX * (VSCMG_MPC_N + 1);
    const vscmg_api_real *Y = U + VSCMG_MPC_NU * VSCMG_MPC_N;
    vscmg_api_real x[VSCMG_MPC_NX];
    double v;
    int i, nonzero = 0, zero = 1;
    FILE *fh = fopen(path, "r");
    if (fh == NULL) {
        printf("plan file: FAILED (cannot open %s)\n", path);
        return 1;
    }
    for (i = 0; i < NPLAN && fscanf(fh, "%lf", &v) == 1; ++i) {
        plan[i] = (vscmg_api_real) v;
    }
    fclose(fh);
    CHECK("plan file", i == NPLAN);
    CHECK("bind", bind(&one) == VSCMG_API_OK);
    CHECK("sample", vscmg_api_mpc_sample(&mpc, x_model0, x) == VSCMG_API_OK);
    CHECK("init plan null", vscmg_api_mpc_init_plan(&one.mem, NULL, U, Y) == VSCMG_API_ERR_ARGUMENT);
    memcpy(bad, plan, sizeof bad);
    bad[(Y - plan) - 1] = INFINITY; /* the last torque */
    CHECK("non-finite plan refused", vscmg_api_mpc_init_plan(&one.mem, bad, bad + (U - plan), bad + (Y - plan))
                                     == VSCMG_API_ERR_NONFINITE && !one.mem.ready);
    CHECK("init", vscmg_api_mpc_init(&one.mem, x) == VSCMG_API_OK);
    memcpy(keep, one.reals, sizeof keep);
    bad[(Y - plan) - 1] = plan[(Y - plan) - 1];
    bad[1] = NAN; /* a state */
    CHECK("non-finite plan leaves the plan", vscmg_api_mpc_init_plan(&one.mem, bad, bad + (U - plan), bad + (Y - plan))
                                             == VSCMG_API_ERR_NONFINITE && memcmp(keep, one.reals, sizeof keep) == 0);
    if (null_y) {
        for (i = 0; i < VSCMG_MPC_NY * (VSCMG_MPC_N + 1); ++i) {
            nonzero += one.mem.Y[i] != 0; /* the warm-up's multipliers (none with Gauss-Newton) */
        }
        printf("multipliers before = %d\n", nonzero);
        CHECK("init plan null y", vscmg_api_mpc_init_plan(&one.mem, X, U, NULL) == VSCMG_API_OK && one.mem.ready
                                  && one.mem.calls == 0
                                  && memcmp(plan, one.reals, (size_t) (Y - plan) * sizeof *plan) == 0);
        for (i = 0; i < VSCMG_MPC_NY * (VSCMG_MPC_N + 1); ++i) {
            zero = zero && one.mem.Y[i] == 0;
        }
        CHECK("null y gives zero multipliers", zero);
    } else {
        CHECK("init plan", vscmg_api_mpc_init_plan(&one.mem, X, U, Y) == VSCMG_API_OK && one.mem.ready
                           && one.mem.calls == 0 && memcmp(plan, one.reals, sizeof plan) == 0);
    }
    return loop_from_plan();
}

int main(int argc, char **argv)
{
    static const vscmg_api_real x_model0[VSCMG_NX] = VSCMG_SCENARIO_X0;
    static const vscmg_api_model model = VSCMG_MODEL;
    static const vscmg_api_real *arg[VSCMG_WORK_ARG];
    static vscmg_api_real *res[VSCMG_WORK_RES];
    static vscmg_api_int iw[VSCMG_WORK_IW];
    static vscmg_api_real w[VSCMG_WORK_W], dx[VSCMG_NX], xm[VSCMG_NX], x_low[VSCMG_NX];
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_sim sim;
    vscmg_api_real x[VSCMG_MPC_NX], bad[VSCMG_MPC_NX], u[VSCMG_MPC_NU], u2[VSCMG_MPC_NU], keep[NPLAN];
    vscmg_api_mpc_info info, info2;
    mpc_storage small;
    int k, rc;

    if (argc > 1 && strcmp(argv[1], "ground") == 0) {
        return from_ground_plan();
    }
    if (argc > 1) {
        return from_plan(argv[1], argc > 2 && strcmp(argv[2], "null-y") == 0);
    }

    /* 1. error codes */
    CHECK("bind", bind(&one) == VSCMG_API_OK);
    CHECK("sample", vscmg_api_mpc_sample(&mpc, x_model0, x) == VSCMG_API_OK);
    CHECK("step before init", vscmg_api_mpc_step(&one.mem, x, u, &info) == VSCMG_API_ERR_MPC);
    {
        vscmg_api_work short_w = VSCMG_API_MPC_WORK(small.arg, small.res, small.iw, small.w);
        short_w.n_w = VSCMG_MPC_WORK_W - 1;
        CHECK("short work", vscmg_api_mpc_bind(&small.mem, &mpc, small.reals, VSCMG_MPC_MEM, short_w)
                            == VSCMG_API_ERR_WORK);
        CHECK("short plan", vscmg_api_mpc_bind(&small.mem, &mpc, small.reals, VSCMG_MPC_MEM - 1,
                                               (vscmg_api_work) VSCMG_API_MPC_WORK(small.arg, small.res, small.iw,
                                                                                    small.w)) == VSCMG_API_ERR_WORK);
    }
    CHECK("null", vscmg_api_mpc_step(NULL, x, u, &info) == VSCMG_API_ERR_ARGUMENT);
    memcpy(bad, x, sizeof bad);
    bad[0] = NAN;
    CHECK("non-finite x0", vscmg_api_mpc_init(&one.mem, bad) == VSCMG_API_ERR_NONFINITE);
    CHECK("init", vscmg_api_mpc_init(&one.mem, x) == VSCMG_API_OK);
    print_vec("plan0", -1, one.reals, NPLAN);
    memcpy(keep, one.reals, sizeof keep);
    CHECK("non-finite x", vscmg_api_mpc_step(&one.mem, bad, u, &info) == VSCMG_API_ERR_NONFINITE);
    CHECK("plan unchanged", memcmp(keep, one.reals, sizeof keep) == 0 && one.mem.calls == 0);

    /* 3. the closed loop, with 2. a second memory interleaved */
    CHECK("bind two", bind(&two) == VSCMG_API_OK && vscmg_api_mpc_init(&two.mem, x) == VSCMG_API_OK);
    rc = vscmg_api_init(&sim, &model, NULL, xm, x_low, x_model0, work);
    for (k = 0; rc == VSCMG_API_OK && k < CALLS; ++k) {
        rc = vscmg_api_mpc_sample(&mpc, sim.x, x);
        if (rc == VSCMG_API_OK) {
            rc = vscmg_api_mpc_step(&one.mem, x, u, &info);
        }
        if (rc == VSCMG_API_OK) {
            rc = vscmg_api_mpc_step(&two.mem, x, u2, &info2);
        }
        if (rc != VSCMG_API_OK) {
            break;
        }
        if (memcmp(u, u2, sizeof u) != 0 || memcmp(one.reals, two.reals, sizeof keep) != 0
            || info.status != info2.status || info.calls != k + 1) {
            printf("interleaved: FAILED at call %d\n", k);
            return 1;
        }
        print_call(k, x, u, &info);
        rc = vscmg_api_run(&sim, u, VSCMG_SCENARIO_DT, VSCMG_MPC_STEPS_PER_PERIOD);
    }
    CHECK("closed loop", rc == VSCMG_API_OK);
    printf("interleaved: ok\n");
    return 0;
}
