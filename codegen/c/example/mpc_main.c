/* Fly the MPC scenario of a `vscmg codegen SCENARIO.toml` output ([mpc] table) with the C API, no
 * Python: the generated model's RK4 step is the plant at the scenario's dt, the generated MPC
 * (vscmg_api_mpc.h) is called every period at the plant's state (sampled at the period's start) and
 * its torques are held over the period's steps, for the scenario's duration.
 *
 * The first call starts from the plan made on the ground when the generated code carries one
 * (K(_MPC_HAS_PLAN): the scenario's [mpc] warm_start is "slew" or a `vscmg slew` file;
 * K(_MPC_INIT_GROUND_PLAN)), else from the warm-up (vscmg_api_mpc_init).
 *
 * Prints one JSON object: the first plan (first_plan: "ground" or "warm-up"), the final sigma_BN,
 * omega_BN_B and gammaDot, the attitude error to the target (attitude_error_deg: final and peak over
 * the calls), torque_integral (the integral of |u_g|^2 + |u_s|^2 of the torques applied,
 * N^2 m^2 s), the peak torques and gimbal rate, the calls with their statuses (converged,
 * iteration_cap, fallbacks), steps, and the time per call on this machine (ms_per_call: mean and
 * max, CPU clock).
 *
 * Build with the Makefile beside this file:  make mpc GEN=DIR [NAME=vscmg]
 */
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "vscmg_api.h"
#include "vscmg_api_mpc.h"

#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */
#include STR(CAT(MODEL, _mpc).h)

/* The first call's plan: the generated ground plan when there is one (K(_MPC_HAS_PLAN) is 0 in #if
 * when the header defines none), else the warm-up. */
#if K(_MPC_HAS_PLAN)
#define FIRST_PLAN "ground"
#define MPC_START(mem, x) K(_MPC_INIT_GROUND_PLAN)(mem)
#else
#define FIRST_PLAN "warm-up"
#define MPC_START(mem, x) vscmg_api_mpc_init((mem), (x))
#endif

/* The MPC's memory and work: large (K(_MPC_WORK_W) reals), so static, not on the stack. */
static vscmg_api_real mpc_reals[K(_MPC_MEM)], mpc_w[K(_MPC_WORK_W)];
static const vscmg_api_real *mpc_arg[K(_MPC_WORK_ARG)];
static vscmg_api_real *mpc_res[K(_MPC_WORK_RES)];
static vscmg_api_int mpc_iw[K(_MPC_WORK_IW)];

static void print_list(const char *key, const vscmg_api_real *v, int n, const char *end)
{
    int i;
    printf("\"%s\": [", key);
    for (i = 0; i < n; ++i) {
        printf("%s%.17g", i ? ", " : "", (double) v[i]);
    }
    printf("]%s", end);
}

/* The principal angle [deg] between two attitudes given as MRPs (through their quaternions). */
static double angle_deg(const vscmg_api_real *s, const vscmg_api_real *r)
{
    double qs[4], qr[4], d = 0, n2;
    int i;
    n2 = (double) (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
    qs[0] = (1 - n2) / (1 + n2);
    for (i = 0; i < 3; ++i) {
        qs[i + 1] = 2 * (double) s[i] / (1 + n2);
    }
    n2 = (double) (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    qr[0] = (1 - n2) / (1 + n2);
    for (i = 0; i < 3; ++i) {
        qr[i + 1] = 2 * (double) r[i] / (1 + n2);
    }
    for (i = 0; i < 4; ++i) {
        d += qs[i] * qr[i];
    }
    d = fabs(d) > 1 ? 1 : fabs(d);
    return 2.0 * acos(d) * 180.0 / 3.14159265358979323846;
}

static void peak_of(double *peak, const vscmg_api_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (fabs((double) v[i]) > *peak) {
            *peak = fabs((double) v[i]);
        }
    }
}

int main(void)
{
    const vscmg_api_model model = K(_MODEL);
    const vscmg_api_mpc mpc = K(_MPC);
    const vscmg_api_real sigma_RN[3] = K(_MPC_SIGMA_RN);
    example_memory m;
    vscmg_api_work work = EXAMPLE_WORK(m);
    vscmg_api_work mwork = VSCMG_API_MPC_WORK(mpc_arg, mpc_res, mpc_iw, mpc_w);
    vscmg_api_sim sim;
    vscmg_api_mpc_memory mem;
    vscmg_api_mpc_info info = { 0, 0, 0, 0, 0, 0, 0 };
    vscmg_api_view v;
    vscmg_api_real x[K(_MPC_NX)], u[K(_MPC_NU)];
    double torque_integral = 0, peak_err = 0, peak_ug = 0, peak_us = 0, peak_gd = 0, err, dt_call, ms_sum = 0,
           ms_max = 0, hold;
    const int n = K(_N_DEVICES), spp = K(_MPC_STEPS_PER_PERIOD);
    long steps, done = 0, capped = 0, converged = 0;
    clock_t c0;
    int i, rc;

    rc = vscmg_api_init(&sim, &model, NULL, m.x, m.x_low, scenario.x0, work);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_mpc_bind(&mem, &mpc, mpc_reals, K(_MPC_MEM), mwork);
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_mpc_sample(&mpc, sim.x, x);
    }
    if (rc == VSCMG_API_OK) {
        rc = MPC_START(&mem, x);
    }
    while (rc == VSCMG_API_OK && done < K(_SCENARIO_STEPS)) {
        peak_of(&peak_gd, vscmg_api_view_of(&sim).gammaDot, n);
        rc = vscmg_api_mpc_sample(&mpc, sim.x, x);
        if (rc != VSCMG_API_OK) {
            break;
        }
        c0 = clock();
        rc = vscmg_api_mpc_step(&mem, x, u, &info);
        dt_call = 1e3 * (double) (clock() - c0) / CLOCKS_PER_SEC;
        if (rc != VSCMG_API_OK) {
            break;
        }
        ms_sum += dt_call;
        ms_max = dt_call > ms_max ? dt_call : ms_max;
        converged += info.status == VSCMG_API_MPC_CONVERGED;
        capped += info.status == VSCMG_API_MPC_ITERATION_CAP;
        err = angle_deg(sim.x + model.x.sigma_BN, sigma_RN);
        peak_err = err > peak_err ? err : peak_err;
        peak_of(&peak_ug, u, n);
        peak_of(&peak_us, u + n, n);
        steps = K(_SCENARIO_STEPS) - done < spp ? K(_SCENARIO_STEPS) - done : spp;
        hold = (double) steps * (double) K(_SCENARIO_DT);
        for (i = 0; i < 2 * n; ++i) {
            torque_integral += (double) (u[i] * u[i]) * hold;
        }
        rc = vscmg_api_run(&sim, u, K(_SCENARIO_DT), steps);
        done += steps;
    }
    if (rc != VSCMG_API_OK) {
        fprintf(stderr, "%s: step %ld, MPC call %ld: %s\n", model.name, sim.steps, mem.calls,
                vscmg_api_strerror(rc));
        return 1;
    }
    v = vscmg_api_view_of(&sim);
    peak_of(&peak_gd, v.gammaDot, n);
    err = angle_deg(v.sigma_BN, sigma_RN);
    printf("{\"first_plan\": \"%s\", ", FIRST_PLAN);
    print_list("sigma_BN", v.sigma_BN, 3, ", ");
    print_list("omega_BN_B", v.omega_BN_B, 3, ", ");
    print_list("gammaDot", v.gammaDot, n, ", ");
    print_list("Omega", v.Omega, n, ", ");
    print_list("sigma_RN", sigma_RN, 3, ", ");
    printf("\"attitude_error_deg\": {\"final\": %.17g, \"peak\": %.17g}, ", err, err > peak_err ? err : peak_err);
    printf("\"torque_integral\": %.17g, \"peak_gimbal_torque\": %.17g, \"peak_wheel_torque\": %.17g, "
           "\"peak_gammaDot\": %.17g, ", torque_integral, peak_ug, peak_us, peak_gd);
    printf("\"steps\": %ld, \"mpc_calls\": %ld, \"converged\": %ld, \"iteration_cap\": %ld, \"fallbacks\": %ld, ",
           sim.steps, mem.calls, converged, capped, mem.fallbacks);
    printf("\"ms_per_call\": {\"mean\": %.6g, \"max\": %.6g}}\n", mem.calls ? ms_sum / (double) mem.calls : 0.0,
           ms_max);
    return 0;
}
