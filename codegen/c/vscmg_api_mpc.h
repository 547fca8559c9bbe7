/* vscmg_api_mpc.h: the onboard MPC of the C API: one real-time SQP step of the scenario's nonlinear MPC
 * per call (docs/mpc.md, "Flight C").
 *
 * Hand-written, the same for every generated MPC (`vscmg codegen` of a scenario with an [mpc] table
 * writes it beside vscmg_api.h, with the generated <name>_mpc.c and <name>_mpc.h). The generated
 * functions are
 *     <name>_mpc_warm_up: (x) -> (X_plan, U_plan, Y_plan)      the first call's start
 *     <name>_mpc_step:    (x, X, U, k, Y) -> (u, X_next, U_next, status, mu, infeasibility, cost, X_plan,
 *                         U_plan, qp_iterations, Y_next, Y_plan)
 * with x the prediction state (its layout: <NAME>_MPC_X_* in <name>_mpc.h; vscmg_api_mpc_sample picks
 * it from the model's state), (X, U) the plan (states at the N + 1 nodes, torques of the N intervals,
 * column-major), Y its multipliers (ny x (N + 1); the exact-Hessian MPC's, none with Gauss-Newton: ny = 0)
 * and k the call's index. This API keeps the plan between calls in the caller's memory:
 * vscmg_api_mpc_init runs the warm-up from x0 (or vscmg_api_mpc_init_plan starts from a plan made on the
 * ground, e.g. `vscmg slew`'s optimum of the same slew), and each vscmg_api_mpc_step takes the sampled state,
 * solves from the shifted plan of the previous call, returns the torques to hold over the period
 * (within their bounds) and keeps the new plan, shifted, for the next call.
 *
 * A call's status: VSCMG_API_MPC_CONVERGED (0), VSCMG_API_MPC_ITERATION_CAP (1: the QP's fixed
 * iterations ended with a usable step) or VSCMG_API_MPC_FALLBACK (2: no usable step; the torques are
 * the previous plan's for this period and the next warm start is that plan shifted), counted in
 * fallbacks. The torques are never NaN.
 *
 * Like vscmg_api.h: no allocation, no global or static data, no I/O; all state in the caller's memory
 * (reentrant; thread-safe on distinct memories). The work arrays are large (<NAME>_MPC_WORK_W reals):
 * give them static storage, not the stack.
 *
 * Use (see example/mpc_main.c):
 *     const vscmg_api_mpc mpc = MYSC_MPC;
 *     static vscmg_api_real reals[MYSC_MPC_MEM], w[MYSC_MPC_WORK_W];
 *     static const vscmg_api_real *arg[MYSC_MPC_WORK_ARG]; static vscmg_api_real *res[MYSC_MPC_WORK_RES];
 *     static vscmg_api_int iw[MYSC_MPC_WORK_IW];
 *     vscmg_api_work work = VSCMG_API_MPC_WORK(arg, res, iw, w);
 *     vscmg_api_mpc_memory mem;
 *     vscmg_api_mpc_bind(&mem, &mpc, reals, MYSC_MPC_MEM, work);
 *     vscmg_api_mpc_sample(&mpc, x_model, x);  vscmg_api_mpc_init(&mem, x);      (before the first period)
 *         or, from a plan made on the ground: vscmg_api_mpc_init_plan(&mem, X_ground, U_ground, NULL);
 *     every period: vscmg_api_mpc_sample(&mpc, x_model, x); vscmg_api_mpc_step(&mem, x, u, &info);
 *                   then hold u over the period (MYSC_MPC_STEPS_PER_PERIOD steps of vscmg_api_step)
 */
#ifndef VSCMG_API_MPC_H_INCLUDED
#define VSCMG_API_MPC_H_INCLUDED

#include <stddef.h> /* NULL, in VSCMG_API_MPC_WORK */

#include "vscmg_api.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What the API needs to know about one generated MPC: initialise with <NAME>_MPC. */
typedef struct {
    const char *name;
    vscmg_api_fn step;      /* (x, X, U, k, Y) -> u, X_next, U_next, status, mu, infeasibility, cost, X_plan,
                                U_plan, qp_iterations, Y_next, Y_plan */
    vscmg_api_fn warm_up;   /* (x) -> X_plan, U_plan, Y_plan */
    int nx, nu, N;          /* prediction states, torques, intervals of the horizon */
    int ny;                 /* rows of the plan's multipliers Y (0: the Gauss-Newton Hessian carries none) */
    int model_nx;           /* size of the model's state that state_index refers to */
    const int *state_index; /* [nx] index in the model's state of each prediction state */
    vscmg_api_real period;  /* [s] MPC sampling period (= the prediction's interval) */
    int steps_per_period;   /* RK4 steps of the scenario's dt per period */
    int mem;                /* reals of a memory's plan (<NAME>_MPC_MEM) */
    int sz_arg, sz_res, sz_iw, sz_w;  /* work of one call, the larger of the two functions (<NAME>_MPC_WORK_*) */
} vscmg_api_mpc;

/* A vscmg_api_work for the MPC's calls from four arrays (no increment array). */
#define VSCMG_API_MPC_WORK(arg, res, iw, w) \
    { (arg), VSCMG_API_COUNT(arg), (res), VSCMG_API_COUNT(res), (iw), VSCMG_API_COUNT(iw), \
      (w), VSCMG_API_COUNT(w), NULL, 0 }

/* The MPC's memory: its plan, the calls made and the work arrays (pointers into the caller's memory). */
typedef struct {
    const vscmg_api_mpc *mpc;
    vscmg_api_real *X;       /* [nx x (N+1)] the plan's states, shifted: the next call's warm start */
    vscmg_api_real *U;       /* [nu x N] the plan's torques, shifted */
    vscmg_api_real *Y;       /* [ny x (N+1)] the plan's multipliers, shifted */
    vscmg_api_real *X_next;  /* [nx x (N+1)] scratch (a call's outputs may not overlap its inputs) */
    vscmg_api_real *U_next;  /* [nu x N] scratch */
    vscmg_api_real *Y_next;  /* [ny x (N+1)] scratch */
    long calls;              /* vscmg_api_mpc_step calls since vscmg_api_mpc_init (the next call's k) */
    long fallbacks;          /* calls of status VSCMG_API_MPC_FALLBACK since vscmg_api_mpc_init */
    int ready;               /* 1 once vscmg_api_mpc_init has run */
    vscmg_api_work work;
} vscmg_api_mpc_memory;

/* What one call did. */
typedef struct {
    int status;                     /* VSCMG_API_MPC_CONVERGED, _ITERATION_CAP or _FALLBACK */
    vscmg_api_real mu;              /* the QP's mean complementarity at its end */
    vscmg_api_real infeasibility;   /* the QP solution's largest violation of a linearised bound */
    vscmg_api_real cost;            /* the predicted cost of the plan the call started from */
    int qp_iterations;              /* QP iterations the call took (each QP stops once converged) */
    long calls;                     /* calls so far, this one included */
    long fallbacks;                 /* fallbacks so far, this one included */
} vscmg_api_mpc_info;

#define VSCMG_API_MPC_CONVERGED 0
#define VSCMG_API_MPC_ITERATION_CAP 1
#define VSCMG_API_MPC_FALLBACK 2

/* Return code (besides vscmg_api.h's): vscmg_api_mpc_step before vscmg_api_mpc_init or _init_plan. */
#define VSCMG_API_ERR_MPC (-7)

/* Bind mem to mpc, its plan in reals [n_reals >= mpc->mem] and its work (sizes checked). */
int vscmg_api_mpc_bind(vscmg_api_mpc_memory *mem, const vscmg_api_mpc *mpc, vscmg_api_real *reals, int n_reals,
                       vscmg_api_work work);

/* The warm-up from the prediction state x0 [nx]: the first call's plan; calls = fallbacks = 0.
 * A non-finite x0 is refused (VSCMG_API_ERR_NONFINITE) and nothing changes. */
int vscmg_api_mpc_init(vscmg_api_mpc_memory *mem, const vscmg_api_real *x0);

/* Start from a given plan instead of the warm-up: X [nx x (N+1)] the states at the N + 1 nodes (the
 * prediction state's layout, column-major: node j at X + j nx), U [nu x N] the torques of the N intervals
 * (interval j at U + j nu), e.g. `vscmg slew`'s optimum of the shrinking form's slew resampled onto the
 * MPC's intervals (docs/mpc.md, [mpc] warm_start), and Y [ny x (N+1)] its multipliers (NULL: zero, what
 * a plan from the ground has; nothing with the Gauss-Newton Hessian, ny = 0). The first call starts from
 * it as from the warm-up's plan (its first node replaced by the sampled state); calls = fallbacks = 0.
 * A plan with a NaN or an infinity is refused (VSCMG_API_ERR_NONFINITE) and nothing changes. */
int vscmg_api_mpc_init_plan(vscmg_api_mpc_memory *mem, const vscmg_api_real *X, const vscmg_api_real *U,
                            const vscmg_api_real *Y);

/* One MPC call at the sampled prediction state x [nx]: u_out [nu] = [u_g, u_s], the torques to hold
 * over the period; info_out (may be NULL) what the call did. The plan is replaced by the new one,
 * shifted. A non-finite x is refused (VSCMG_API_ERR_NONFINITE) and nothing changes. */
int vscmg_api_mpc_step(vscmg_api_mpc_memory *mem, const vscmg_api_real *x, vscmg_api_real *u_out,
                       vscmg_api_mpc_info *info_out);

/* The prediction state x [nx] of a state of the model x_model [model_nx] (the plant's, layout of the
 * generated model header): x[i] = x_model[state_index[i]]. */
int vscmg_api_mpc_sample(const vscmg_api_mpc *mpc, const vscmg_api_real *x_model, vscmg_api_real *x);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* VSCMG_API_MPC_H_INCLUDED */
