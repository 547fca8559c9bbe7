/* vscmg_harness_mpc.c: the program `vscmg codegen --target` builds to measure a generated MPC where it
 * runs (an ARM core in an emulator).
 *
 * The scenario's closed loop in parts: harness_mpc_init() starts the plant (the generated model, the
 * scenario's initial state) and the MPC's memory: from the plan made on the ground when the generated
 * code carries one (K(_MPC_HAS_PLAN): the scenario's [mpc] warm_start is "slew" or a `vscmg slew` file;
 * K(_MPC_INIT_GROUND_PLAN)), else by the warm-up (vscmg_api_mpc_init), as example/mpc_main.c starts;
 * harness_mpc_first_plan says which (1 the ground plan, 0 the warm-up). harness_mpc_call() makes one
 * MPC call at the plant's state (the emulator counts its instructions and measures its stack); harness_mpc_hold()
 * holds its torques over the period's RK4 steps. What a call saw and did is left in harness_mpc_x
 * (the sampled prediction state), harness_mpc_u, harness_mpc_info (status, mu, infeasibility, cost,
 * calls, fallbacks) and the plan in harness_mpc_reals (X, U, Y), which the emulator reads. main() flies
 * the scenario's steps (unused by the emulator, which calls the functions above directly: no C
 * start-up code runs; the static data below is zero-initialised or constant).
 *
 * Compile with -DMODEL=<name> -DMODEL_UC=<NAME> -DVSCMG_API_REAL=<double|float> and the generated
 * folder on the include path.
 */
#include "vscmg_api.h"
#include "vscmg_api_mpc.h"
#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */
#include STR(CAT(MODEL, _mpc).h)

/* The first call's plan: the generated ground plan when there is one (K(_MPC_HAS_PLAN) is 0 in #if
 * when the header defines none), else the warm-up. */
#if K(_MPC_HAS_PLAN)
#define FIRST_PLAN_GROUND 1
#define MPC_START(mem, x) K(_MPC_INIT_GROUND_PLAN)(mem)
#else
#define FIRST_PLAN_GROUND 0
#define MPC_START(mem, x) vscmg_api_mpc_init((mem), (x))
#endif

long harness_mpc_init(void);
long harness_mpc_call(void);
long harness_mpc_hold(void);

/* The harness's own state (file scope: the emulator calls it part by part). The generated code and
 * the API keep none. */
vscmg_api_real harness_x[K(_NX)];
vscmg_api_real harness_mpc_x[K(_MPC_NX)];
vscmg_api_real harness_mpc_u[K(_MPC_NU)];
vscmg_api_real harness_mpc_info[6];
vscmg_api_real harness_mpc_reals[K(_MPC_MEM)];
const int harness_mpc_first_plan = FIRST_PLAN_GROUND; /* 1: the ground plan, 0: the warm-up */
static vscmg_api_real x_low[K(_NX)], w[K(_WORK_W)], dx[K(_NX)];
static const vscmg_api_real *arg[K(_WORK_ARG)];
static vscmg_api_real *res[K(_WORK_RES)];
static vscmg_api_int iw[K(_WORK_IW)];
static vscmg_api_real mpc_w[K(_MPC_WORK_W)];
static const vscmg_api_real *mpc_arg[K(_MPC_WORK_ARG)];
static vscmg_api_real *mpc_res[K(_MPC_WORK_RES)];
static vscmg_api_int mpc_iw[K(_MPC_WORK_IW)];
static vscmg_api_model model = K(_MODEL);
static vscmg_api_mpc mpc = K(_MPC);
static vscmg_api_sim sim;
static vscmg_api_mpc_memory mem;

long harness_mpc_init(void)
{
    vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
    vscmg_api_work mwork = VSCMG_API_MPC_WORK(mpc_arg, mpc_res, mpc_iw, mpc_w);
    long rc = vscmg_api_init(&sim, &model, SCENARIO_P, harness_x, x_low, scenario.x0, work);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_mpc_bind(&mem, &mpc, harness_mpc_reals, K(_MPC_MEM), mwork);
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_mpc_sample(&mpc, harness_x, harness_mpc_x);
    }
    return rc == VSCMG_API_OK ? MPC_START(&mem, harness_mpc_x) : rc;
}

long harness_mpc_call(void)
{
    vscmg_api_mpc_info info;
    long rc = vscmg_api_mpc_sample(&mpc, harness_x, harness_mpc_x);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_mpc_step(&mem, harness_mpc_x, harness_mpc_u, &info);
    }
    if (rc == VSCMG_API_OK) {
        harness_mpc_info[0] = (vscmg_api_real) info.status;
        harness_mpc_info[1] = info.mu;
        harness_mpc_info[2] = info.infeasibility;
        harness_mpc_info[3] = info.cost;
        harness_mpc_info[4] = (vscmg_api_real) info.calls;
        harness_mpc_info[5] = (vscmg_api_real) info.fallbacks;
    }
    return rc;
}

long harness_mpc_hold(void)
{
    return vscmg_api_run(&sim, harness_mpc_u, K(_SCENARIO_DT), K(_MPC_STEPS_PER_PERIOD));
}

int main(void)
{
    long k, rc = harness_mpc_init();
    for (k = 0; rc == VSCMG_API_OK && (k + 1) * K(_MPC_STEPS_PER_PERIOD) <= K(_SCENARIO_STEPS); ++k) {
        rc = harness_mpc_call();
        if (rc == VSCMG_API_OK) {
            rc = harness_mpc_hold();
        }
    }
    return rc == VSCMG_API_OK ? 0 : 1;
}
