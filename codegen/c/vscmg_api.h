/* vscmg_api.h: a thin C API over the code that `vscmg codegen` generates.
 *
 * Hand-written, the same for every generated model. It integrates one spacecraft one RK4 step per
 * call and evaluates its energy and angular momentum, with the generated <name>_rk4_increment
 * (= <name>_rk4_step(x) - x, computed without cancellation) and <name>_energy. The increment is added
 * to the state with compensated (Kahan) summation: the low-order bits that x + dx rounds away are
 * kept in x_low and carried into the next step, so a float build keeps a 7e6 m orbit radius to its
 * last bit over many steps (plain float addition loses up to 0.25 m per step there). It allocates nothing, keeps no global or static state and writes no
 * global data: every call works on the caller's vscmg_api_sim and the memory the caller hands it,
 * so any number of simulations may run at once (reentrant, thread-safe on distinct sims).
 *
 * Use (see example/main.c):
 *     #include "vscmg_api.h"
 *     #include "mysc.h"                    (generated: vscmg codegen SC.toml -o DIR --name mysc)
 *     const vscmg_api_model model = MYSC_MODEL;
 *     const vscmg_api_real *arg[MYSC_WORK_ARG]; vscmg_api_real *res[MYSC_WORK_RES];
 *     vscmg_api_int iw[MYSC_WORK_IW]; vscmg_api_real w[MYSC_WORK_W], dx[MYSC_NX];
 *     vscmg_api_real x[MYSC_NX], x_low[MYSC_NX];
 *     vscmg_api_work work = VSCMG_API_WORK(arg, res, iw, w, dx);
 *     vscmg_api_sim sim;
 *     vscmg_api_init(&sim, &model, NULL, x, x_low, x0, work);  (p = NULL for a baked build)
 *     vscmg_api_step(&sim, u, dt);                              (once per step)
 *
 * Do not compile vscmg_api.c with -ffast-math (or -fassociative-math): it would delete the
 * compensation.
 *
 * Precision: vscmg_api_real is double unless VSCMG_API_REAL is defined (compile the API and your
 * code with -DVSCMG_API_REAL=float for a `vscmg codegen --float` model). A mismatch is caught at
 * compile time (the model's function pointers do not convert) and again by vscmg_api_init.
 * vscmg_api_int is CasADi's default casadi_int, long long int.
 *
 * Units: SI, angles in rad, rates in rad/s; the state layout is in the generated header.
 */
#ifndef VSCMG_API_H_INCLUDED
#define VSCMG_API_H_INCLUDED

#ifdef __cplusplus
extern "C" {
#endif

#ifndef VSCMG_API_REAL
#define VSCMG_API_REAL double
#endif

typedef VSCMG_API_REAL vscmg_api_real;
typedef long long int vscmg_api_int;

/* The signature of every generated function (CasADi's calling convention). */
typedef int (*vscmg_api_fn)(const vscmg_api_real **arg, vscmg_api_real **res, vscmg_api_int *iw,
                            vscmg_api_real *w, int mem);

/* Offset in x of each state group. */
typedef struct {
    int r_BN_N, v_BN_N, sigma_BN, omega_BN_B, gamma, gammaDot, Omega, theta;
} vscmg_api_layout;

/* What the API needs to know about one generated model: initialise with <NAME>_MODEL. */
typedef struct {
    const char *name;
    int nx, nu, np;          /* sizes of x, u and p (np 0: parameters baked in) */
    int n_devices, n_theta;  /* devices; devices carrying a wheel angle theta */
    int is_float;            /* 1: the model was generated with --float */
    vscmg_api_layout x;      /* state layout */
    int sz_arg, sz_res, sz_iw, sz_w;  /* work of one API call (<NAME>_WORK_*) */
    vscmg_api_fn rk4_increment;  /* (x, u, dt [, p]) -> dx = x_next - x */
    vscmg_api_fn energy;     /* (x [, p]) -> totOrbEnergy, totRotEnergy, totOrbAngMomPntN_N, totRotAngMomPntC_N */
} vscmg_api_model;

/* Caller-owned scratch memory, with the number of elements of each array. */
typedef struct {
    const vscmg_api_real **arg; int n_arg;
    vscmg_api_real **res; int n_res;
    vscmg_api_int *iw; int n_iw;
    vscmg_api_real *w; int n_w;
    vscmg_api_real *dx; int n_dx;  /* [nx]: the step's increment before it is accepted */
} vscmg_api_work;

/* A vscmg_api_work from five arrays (not pointers: their element counts are taken with sizeof). */
#define VSCMG_API_COUNT(a) ((int) (sizeof(a) / sizeof((a)[0])))
#define VSCMG_API_WORK(arg, res, iw, w, dx) \
    { (arg), VSCMG_API_COUNT(arg), (res), VSCMG_API_COUNT(res), (iw), VSCMG_API_COUNT(iw), \
      (w), VSCMG_API_COUNT(w), (dx), VSCMG_API_COUNT(dx) }

/* One simulation: the model, its parameters, the state and the scratch memory (all caller-owned). */
typedef struct {
    const vscmg_api_model *model;
    const vscmg_api_real *p;  /* [np] parameter vector (vector builds); NULL for baked builds */
    vscmg_api_real *x;        /* [nx] current state, updated in place by vscmg_api_step */
    vscmg_api_real *x_low;    /* [nx] what rounding took off x (compensated summation); 0 after init */
    vscmg_api_real t;         /* [s] time since vscmg_api_init */
    long steps;               /* steps taken since vscmg_api_init */
    vscmg_api_work work;
} vscmg_api_sim;

/* Energy and angular momentum (Basilisk's names and definitions). */
typedef struct {
    vscmg_api_real totOrbEnergy;           /* [J] */
    vscmg_api_real totRotEnergy;           /* [J] */
    vscmg_api_real totOrbAngMomPntN_N[3];  /* [kg m^2/s] */
    vscmg_api_real totRotAngMomPntC_N[3];  /* [kg m^2/s] */
} vscmg_api_figures;

/* Pointers into sim->x by state group (entries of absent groups: pointer to x + nx, length 0). */
typedef struct {
    const vscmg_api_real *r_BN_N;      /* [3] m, position of B relative to N, in N */
    const vscmg_api_real *v_BN_N;      /* [3] m/s */
    const vscmg_api_real *sigma_BN;    /* [3] MRP of B relative to N */
    const vscmg_api_real *omega_BN_B;  /* [3] rad/s, in B */
    const vscmg_api_real *gamma;       /* [n_devices] rad */
    const vscmg_api_real *gammaDot;    /* [n_devices] rad/s */
    const vscmg_api_real *Omega;       /* [n_devices] rad/s */
    const vscmg_api_real *theta;       /* [n_theta] rad */
} vscmg_api_view;

/* Return codes. */
#define VSCMG_API_OK 0
#define VSCMG_API_ERR_ARGUMENT (-1)   /* a NULL pointer where one is needed (p for a vector build) */
#define VSCMG_API_ERR_WORK (-2)       /* a work array is shorter than the model needs */
#define VSCMG_API_ERR_PRECISION (-3)  /* model generated for the other precision than vscmg_api_real */
#define VSCMG_API_ERR_MODEL (-4)      /* a generated function returned non-zero */
#define VSCMG_API_ERR_NONFINITE (-5)  /* the step produced NaN or inf: the state is left unchanged */

/* Bind sim to model, parameters p, state storage x [nx] (set to x0, which may be x itself) and
 * x_low [nx] (set to 0), and work. t and steps start at 0. */
int vscmg_api_init(vscmg_api_sim *sim, const vscmg_api_model *model, const vscmg_api_real *p,
                   vscmg_api_real *x, vscmg_api_real *x_low, const vscmg_api_real *x0, vscmg_api_work work);

/* Replace the state (an estimator's update, a reset): x = x_new, x_low = 0; t and steps are kept. */
int vscmg_api_set_state(vscmg_api_sim *sim, const vscmg_api_real *x_new);

/* One RK4 step of dt seconds with the commanded torques u [nu] = [u_g, u_s] held over the step
 * (conditioned once, from the state at its start): x += dx, compensated (when the step switches
 * sigma_BN to its shadow set, sigma_BN's compensation restarts at 0). On error nothing changes. */
int vscmg_api_step(vscmg_api_sim *sim, const vscmg_api_real *u, vscmg_api_real dt);

/* steps calls of vscmg_api_step with the same u and dt; stops at the first error. */
int vscmg_api_run(vscmg_api_sim *sim, const vscmg_api_real *u, vscmg_api_real dt, long steps);

/* Energy and angular momentum of the current state. */
int vscmg_api_energy(vscmg_api_sim *sim, vscmg_api_figures *out);

/* Named views of the current state. */
vscmg_api_view vscmg_api_view_of(const vscmg_api_sim *sim);

/* A short English description of a return code. */
const char *vscmg_api_strerror(int code);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* VSCMG_API_H_INCLUDED */
