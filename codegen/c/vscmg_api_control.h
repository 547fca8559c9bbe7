/* vscmg_api_control.h: the closed loop of the C API: Basilisk's VSCMG FSW chain flying the model.
 *
 * Hand-written, the same for every generated closed-loop scenario (`vscmg codegen` of a scenario with
 * a [control] table writes it beside vscmg_api.h). One call of vscmg_api_control_step is one FSW
 * period: sample the navigation (sigma_BN, omega_BN_B: the current state) and the devices (gamma,
 * gammaDot, Omega: the state one RK4 step before the period started, as Basilisk's effector reports
 * them; the current state with sampling = "synchronous"), run the generated <name>_fsw_chain
 * (guidance, mrpFeedback, vscmgVelocitySteering, vscmgGimbalRateServo), then hold its command u over
 * `steps` calls of vscmg_api_step (the effector's command conditioning is applied in every step).
 * vscmg_api_control_hold gives each FSW call's number of steps under the scenario's schedule, and
 * vscmg_api_control_run flies a whole run with them (docs/control.md, "Scheduling").
 *
 * Like vscmg_api.h: no allocation, no global or static data, all state in the caller's structs and
 * memory (reentrant; thread-safe on distinct simulations and controllers).
 *
 * Use (see example/control_main.c):
 *     const vscmg_api_control control = MYSC_CONTROL;
 *     vscmg_api_real mem[MYSC_CONTROL_MEM];
 *     const vscmg_api_real *carg[MYSC_CONTROL_WORK_ARG]; vscmg_api_real *cres[MYSC_CONTROL_WORK_RES];
 *     vscmg_api_int ciw[MYSC_CONTROL_WORK_IW]; vscmg_api_real cw[MYSC_CONTROL_WORK_W];
 *     vscmg_api_work cwork = VSCMG_API_CONTROL_WORK(carg, cres, ciw, cw);
 *     vscmg_api_controller fsw;
 *     vscmg_api_control_init(&fsw, &control, &sim, mem, MYSC_CONTROL_MEM, cwork);   (after vscmg_api_init)
 *     vscmg_api_control_run(&fsw, &sim, MYSC_SCENARIO_STEPS);        (or vscmg_api_control_step per call)
 */
#ifndef VSCMG_API_CONTROL_H_INCLUDED
#define VSCMG_API_CONTROL_H_INCLUDED

#include "vscmg_api.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What the API needs to know about one generated closed loop: initialise with <NAME>_CONTROL. */
typedef struct {
    const char *name;
    vscmg_api_fn fsw_chain;  /* (sigma_BN, omega_BN_B, gamma, gammaDot, Omega, z, dt) -> z_next, sigma_BR,
                                torqueRequestBody, u, gimbalRates, wheelAccels, delta, W_s */
    int n_devices;
    int steps_per_fsw;       /* RK4 steps per FSW period, fsw_dt / dt */
    int fsw_first;           /* 1: Basilisk's FSW task runs before the dynamics task */
    int synchronous;         /* 1: the devices are sampled with the hub (not Basilisk's) */
    vscmg_api_real dt;       /* [s] the integrator step the scenario's schedule is for */
    vscmg_api_real fsw_dt_clock;  /* [s] mrpFeedback's dt after its first two calls (Basilisk's ns clock) */
    int mem;                 /* reals of a controller's memory (<NAME>_CONTROL_MEM) */
    int sz_arg, sz_res, sz_iw, sz_w;  /* work of the chain's call (<NAME>_CONTROL_WORK_*) */
} vscmg_api_control;

/* A vscmg_api_work for the chain's call from four arrays (no increment array). */
#define VSCMG_API_CONTROL_WORK(arg, res, iw, w) \
    { (arg), VSCMG_API_COUNT(arg), (res), VSCMG_API_COUNT(res), (iw), VSCMG_API_COUNT(iw), \
      (w), VSCMG_API_COUNT(w), NULL, 0 }

/* One controller: its state and what its last call computed (pointers into the caller's memory). */
typedef struct {
    const vscmg_api_control *control;
    vscmg_api_real *x_dev;             /* [3N] gamma, gammaDot, Omega: the device sample of the next call */
    vscmg_api_real *z;                 /* [3] N m s: mrpFeedback's integral */
    vscmg_api_real *sigma_BR;          /* [3] attitude error of the last call */
    vscmg_api_real *torqueRequestBody; /* [3] N m */
    vscmg_api_real *u;                 /* [2N] N m: the command held, [u_g, u_s] */
    vscmg_api_real *gimbalRates;       /* [N] rad/s: steering's desired gimbal rates */
    vscmg_api_real *wheelAccels;       /* [N] rad/s^2: steering's desired wheel accelerations */
    vscmg_api_real *delta;             /* [1] steering's singularity measure */
    vscmg_api_real *W_s;               /* [N] steering's wheel-mode weights */
    vscmg_api_real *z_next;            /* [3] scratch */
    long calls;                        /* FSW calls made since vscmg_api_control_init */
    vscmg_api_work work;
} vscmg_api_controller;

/* Return code (besides vscmg_api.h's): the simulation's step is not the one the schedule is for. */
#define VSCMG_API_ERR_CONTROL (-6)

/* Bind c to control and a simulation already initialised with vscmg_api_init (its current state is
 * the device sample of the first call; z = 0; calls = 0). mem holds n_mem >= control->mem reals. */
int vscmg_api_control_init(vscmg_api_controller *c, const vscmg_api_control *control, const vscmg_api_sim *sim,
                           vscmg_api_real *mem, int n_mem, vscmg_api_work work);

/* One FSW call on sim's current state, then its command held over `steps` RK4 steps of control->dt
 * (0: computed, not integrated). The device sample of the next call is the state one step before the
 * end (the current one when steps is 0). On an error of a step, the steps before it stand. */
int vscmg_api_control_step(vscmg_api_controller *c, vscmg_api_sim *sim, long steps);

/* RK4 steps FSW call k holds its command over, in a run of total_steps steps (-1 once k is past the
 * last call): dyn_first holds (t_k, t_k+1], fsw_first (t_k - dt, t_k+1 - dt], both cut at the end. */
long vscmg_api_control_hold(const vscmg_api_control *control, long k, long total_steps);

/* Every FSW call of a run of total_steps steps from t = 0 (calls vscmg_api_control_step). */
int vscmg_api_control_run(vscmg_api_controller *c, vscmg_api_sim *sim, long total_steps);

/* The attitude error sigma_BR [3] of sim's current state (the chain's guidance; nothing else changes). */
int vscmg_api_control_error(vscmg_api_controller *c, const vscmg_api_sim *sim, vscmg_api_real *sigma_BR);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* VSCMG_API_CONTROL_H_INCLUDED */
