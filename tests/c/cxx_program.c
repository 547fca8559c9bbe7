/* A program in the common part of C99 and C++20 (designated initialisers in declaration order, no
 * implicit conversions from void *) that uses a generated folder named vscmg through every header
 * `vscmg codegen` writes: the model's (vscmg.h: the binding VSCMG_MODEL, the generated runner
 * vscmg_rk4_run), with -DWITH_MPC the MPC's (vscmg_mpc.h: the binding VSCMG_MPC and its table
 * vscmg_mpc_state_index, the ground plan's arrays when VSCMG_MPC_HAS_PLAN is defined) and with
 * -DWITH_CONTROL the closed loop's (VSCMG_CONTROL). Compiled as C++ with g++ and linked against the
 * generated C compiled by gcc, it compiles only if every object the headers declare has C linkage
 * under C++ (see below) and links to the C objects (tests/test_codegen_cxx.py); compiled as C it gives
 * the numbers to compare with.
 *
 * Prints "name = numbers" lines (17 significant digits): "run" the scenario's state after one RK4 step
 * of vscmg_rk4_run, "step" the same step through vscmg_api_step; with WITH_MPC "state_index", "start" 0
 * (the warm-up) or 1 (the generated ground plan), "plan" the memory's plan after the start (X, U, Y),
 * "ground" the generated arrays themselves (X, U, Y; with a ground plan only), "u" the first call's
 * torques and "status"; with WITH_CONTROL "control" the attitude error after one FSW period. Exit 1
 * (and a line on stderr) on an API error.
 */
#include <stdio.h>

#include "vscmg_api.h"
#include "vscmg.h"
#ifdef WITH_MPC
#include "vscmg_api_mpc.h"
#include "vscmg_mpc.h"
#endif
#ifdef WITH_CONTROL
#include "vscmg_api_control.h"
#endif

/* Under C++, the objects the headers declare, declared again with C linkage: a C++ compiler refuses
 * the program ("conflicting declaration ... with 'C' linkage") when a header gave one C++ linkage.
 * g++ names a variable of either linkage alike (the Itanium ABI), so that it would link; a compiler of
 * the MSVC ABI would not: it names a C++ variable otherwise (?vscmg_mpc_state_index@@3QBHB). */
#ifdef __cplusplus
extern "C" {
#ifdef WITH_MPC
extern const int vscmg_mpc_state_index[VSCMG_MPC_NX];
#ifdef VSCMG_MPC_HAS_PLAN
extern const casadi_real vscmg_mpc_plan_X[VSCMG_MPC_PLAN_X_SIZE];
extern const casadi_real vscmg_mpc_plan_U[VSCMG_MPC_PLAN_U_SIZE];
#if VSCMG_MPC_PLAN_Y_SIZE > 0
extern const casadi_real vscmg_mpc_plan_Y[VSCMG_MPC_PLAN_Y_SIZE];
#endif
#endif
#endif
}
#endif

#define CHECK(rc, what) \
    do { \
        if ((rc) != VSCMG_API_OK) { \
            fprintf(stderr, "%s: %s\n", what, vscmg_api_strerror(rc)); \
            return 1; \
        } \
    } while (0)

static void print_vec(const char *key, const vscmg_api_real *v, int n)
{
    int i;
    printf("%s =", key);
    for (i = 0; i < n; ++i) {
        printf(" %.17g", (double) v[i]);
    }
    printf("\n");
}

static const vscmg_api_real x0[VSCMG_NX] = VSCMG_SCENARIO_X0;
static const vscmg_api_real u0[VSCMG_NU] = VSCMG_SCENARIO_U;
static const vscmg_api_real *arg[VSCMG_WORK_ARG];
static vscmg_api_real *res[VSCMG_WORK_RES];
static vscmg_api_int iw[VSCMG_WORK_IW];
static vscmg_api_real w[VSCMG_WORK_W], dx[VSCMG_NX], x[VSCMG_NX], x_low[VSCMG_NX], x_run[VSCMG_NX],
    X_run[VSCMG_NX];

#ifdef WITH_MPC
static vscmg_api_real mpc_reals[VSCMG_MPC_MEM], mpc_w[VSCMG_MPC_WORK_W];
static const vscmg_api_real *mpc_arg[VSCMG_MPC_WORK_ARG];
static vscmg_api_real *mpc_res[VSCMG_MPC_WORK_RES];
static vscmg_api_int mpc_iw[VSCMG_MPC_WORK_IW];
#endif

#ifdef WITH_CONTROL
static vscmg_api_real control_mem[VSCMG_CONTROL_MEM], cw[VSCMG_CONTROL_WORK_W];
static const vscmg_api_real *carg[VSCMG_CONTROL_WORK_ARG];
static vscmg_api_real *cres[VSCMG_CONTROL_WORK_RES];
static vscmg_api_int ciw[VSCMG_CONTROL_WORK_IW];
#endif

int main(void)
{
    const vscmg_api_model model = VSCMG_MODEL;
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_sim sim;
    int i;
    long done;

    for (i = 0; i < VSCMG_NX; ++i) {
        x_run[i] = x0[i];
    }
    done = vscmg_rk4_run(x_run, u0, VSCMG_SCENARIO_DT, 1, 1, X_run, NULL);
    CHECK(done == 1 ? VSCMG_API_OK : VSCMG_API_ERR_MODEL, "vscmg_rk4_run");
    print_vec("run", X_run, VSCMG_NX);
    CHECK(vscmg_api_init(&sim, &model, NULL, x, x_low, x0, work), "vscmg_api_init");
    CHECK(vscmg_api_step(&sim, u0, VSCMG_SCENARIO_DT), "vscmg_api_step");
    print_vec("step", sim.x, VSCMG_NX);
#ifdef WITH_MPC
    {
        const vscmg_api_mpc mpc = VSCMG_MPC;
        vscmg_api_work mwork = VSCMG_API_MPC_WORK(mpc_arg, mpc_res, mpc_iw, mpc_w);
        vscmg_api_mpc_memory mem;
        vscmg_api_mpc_info info;
        vscmg_api_real xs[VSCMG_MPC_NX], u[VSCMG_MPC_NU], index[VSCMG_MPC_NX], start;
        const int nX = VSCMG_MPC_NX * (VSCMG_MPC_N + 1), nU = VSCMG_MPC_NU * VSCMG_MPC_N,
                  nY = VSCMG_MPC_NY * (VSCMG_MPC_N + 1);
        for (i = 0; i < VSCMG_MPC_NX; ++i) {
            index[i] = (vscmg_api_real) vscmg_mpc_state_index[i];
        }
        print_vec("state_index", index, VSCMG_MPC_NX);
        CHECK(vscmg_api_mpc_bind(&mem, &mpc, mpc_reals, VSCMG_MPC_MEM, mwork), "vscmg_api_mpc_bind");
        CHECK(vscmg_api_mpc_sample(&mpc, x0, xs), "vscmg_api_mpc_sample");
#ifdef VSCMG_MPC_HAS_PLAN
        start = 1;
        CHECK(VSCMG_MPC_INIT_GROUND_PLAN(&mem), "VSCMG_MPC_INIT_GROUND_PLAN");
#else
        start = 0;
        CHECK(vscmg_api_mpc_init(&mem, xs), "vscmg_api_mpc_init");
#endif
        print_vec("start", &start, 1);
        print_vec("plan", mpc_reals, nX + nU + nY);
#ifdef VSCMG_MPC_HAS_PLAN
        {
            static vscmg_api_real ground[VSCMG_MPC_PLAN_X_SIZE + VSCMG_MPC_PLAN_U_SIZE + VSCMG_MPC_PLAN_Y_SIZE];
            for (i = 0; i < VSCMG_MPC_PLAN_X_SIZE; ++i) {
                ground[i] = vscmg_mpc_plan_X[i];
            }
            for (i = 0; i < VSCMG_MPC_PLAN_U_SIZE; ++i) {
                ground[VSCMG_MPC_PLAN_X_SIZE + i] = vscmg_mpc_plan_U[i];
            }
#if VSCMG_MPC_PLAN_Y_SIZE > 0
            for (i = 0; i < VSCMG_MPC_PLAN_Y_SIZE; ++i) {
                ground[VSCMG_MPC_PLAN_X_SIZE + VSCMG_MPC_PLAN_U_SIZE + i] = vscmg_mpc_plan_Y[i];
            }
#endif
            print_vec("ground", ground, VSCMG_MPC_PLAN_X_SIZE + VSCMG_MPC_PLAN_U_SIZE + VSCMG_MPC_PLAN_Y_SIZE);
        }
#endif
        CHECK(vscmg_api_mpc_step(&mem, xs, u, &info), "vscmg_api_mpc_step");
        print_vec("u", u, VSCMG_MPC_NU);
        start = (vscmg_api_real) info.status;
        print_vec("status", &start, 1);
    }
#endif
#ifdef WITH_CONTROL
    {
        const vscmg_api_control control = VSCMG_CONTROL;
        vscmg_api_work cwork = VSCMG_API_CONTROL_WORK(carg, cres, ciw, cw);
        vscmg_api_controller fsw;
        vscmg_api_real sigma_BR[3];
        CHECK(vscmg_api_control_init(&fsw, &control, &sim, control_mem, VSCMG_CONTROL_MEM, cwork),
              "vscmg_api_control_init");
        CHECK(vscmg_api_control_step(&fsw, &sim, VSCMG_CONTROL_STEPS_PER_FSW), "vscmg_api_control_step");
        CHECK(vscmg_api_control_error(&fsw, &sim, sigma_BR), "vscmg_api_control_error");
        print_vec("control", sigma_BR, 3);
    }
#endif
    return 0;
}
