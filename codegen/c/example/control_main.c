/* Fly the closed-loop scenario of a `vscmg codegen SCENARIO.toml` output ([control] table) with the C
 * API, no Python: Basilisk's VSCMG FSW chain every fsw_dt, its command held over the RK4 steps between,
 * as the scenario's schedule says (vscmg_api_control.h).
 *
 * Prints what `vscmg simulate SCENARIO.toml --json` prints, as one JSON object: the final state by
 * group, the energy and angular momentum at the start and the end, steps, wall_s (seconds flying),
 * sigma_BR (at the final state), attitude_error_deg (final, and peak over the FSW calls),
 * peak_gimbal_torque and peak_wheel_torque (commanded, over the FSW calls), peak_gammaDot (over the
 * states at the start of each hold and the end) and fsw_steps (FSW calls). (Not "conserved": which
 * figures a scenario conserves is the command line's reading of the scenario.)
 *
 * Build with the Makefile beside this file:  make control GEN=DIR [NAME=vscmg]
 */
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "vscmg_api.h"
#include "vscmg_api_control.h"

#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */

static void print_list(const char *key, const vscmg_api_real *v, int n, const char *end)
{
    int i;
    printf("\"%s\": [", key);
    for (i = 0; i < n; ++i) {
        printf("%s%.17g", i ? ", " : "", (double) v[i]);
    }
    printf("]%s", end);
}

static void print_figure(const char *key, const vscmg_api_real *a, const vscmg_api_real *b, int n)
{
    if (n == 1) {
        printf("\"%s\": {\"initial\": %.17g, \"final\": %.17g}, ", key, (double) a[0], (double) b[0]);
        return;
    }
    printf("\"%s\": {", key);
    print_list("initial", a, n, ", ");
    print_list("final", b, n, "}, ");
}

static double error_deg(const vscmg_api_real *s)
{
    double n = sqrt((double) (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]));
    return 4.0 * atan(n) * 180.0 / 3.14159265358979323846;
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
    const vscmg_api_control control = K(_CONTROL);
    example_memory m;
    vscmg_api_work work = EXAMPLE_WORK(m);
    const vscmg_api_real *carg[K(_CONTROL_WORK_ARG)];
    vscmg_api_real *cres[K(_CONTROL_WORK_RES)];
    vscmg_api_int ciw[K(_CONTROL_WORK_IW)];
    vscmg_api_real cw[K(_CONTROL_WORK_W)];
    vscmg_api_real mem[K(_CONTROL_MEM)];
    vscmg_api_work cwork = VSCMG_API_CONTROL_WORK(carg, cres, ciw, cw);
    vscmg_api_sim sim;
    vscmg_api_controller fsw;
    vscmg_api_figures e0, e1;
    vscmg_api_view v;
    vscmg_api_real sigma_BR[3];
    double peak_err = 0, peak_ug = 0, peak_us = 0, peak_gd = 0, final_err, wall;
    const int n = K(_N_DEVICES);
    long k, steps;
    clock_t c0;
    int rc;

    rc = vscmg_api_init(&sim, &model, NULL, m.x, m.x_low, scenario.x0, work);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_control_init(&fsw, &control, &sim, mem, K(_CONTROL_MEM), cwork);
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_energy(&sim, &e0);
    }
    c0 = clock();
    for (k = 0; rc == VSCMG_API_OK && (steps = vscmg_api_control_hold(&control, k, K(_SCENARIO_STEPS))) >= 0; ++k) {
        if (steps > 0) {
            peak_of(&peak_gd, vscmg_api_view_of(&sim).gammaDot, n);
        }
        rc = vscmg_api_control_step(&fsw, &sim, steps);
        if (rc == VSCMG_API_OK) {
            double e = error_deg(fsw.sigma_BR);
            peak_err = e > peak_err ? e : peak_err;
            peak_of(&peak_ug, fsw.u, n);
            peak_of(&peak_us, fsw.u + n, n);
        }
    }
    wall = (double) (clock() - c0) / CLOCKS_PER_SEC;
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_energy(&sim, &e1);
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_control_error(&fsw, &sim, sigma_BR);
    }
    if (rc != VSCMG_API_OK) {
        fprintf(stderr, "%s: step %ld: %s\n", model.name, sim.steps, vscmg_api_strerror(rc));
        return 1;
    }
    v = vscmg_api_view_of(&sim);
    peak_of(&peak_gd, v.gammaDot, n);
    final_err = error_deg(sigma_BR);
    printf("{");
    print_list("r_BN_N", v.r_BN_N, 3, ", ");
    print_list("v_BN_N", v.v_BN_N, 3, ", ");
    print_list("sigma_BN", v.sigma_BN, 3, ", ");
    print_list("omega_BN_B", v.omega_BN_B, 3, ", ");
    print_list("gamma", v.gamma, n, ", ");
    print_list("gammaDot", v.gammaDot, n, ", ");
    print_list("Omega", v.Omega, n, ", ");
    print_figure("totOrbEnergy", &e0.totOrbEnergy, &e1.totOrbEnergy, 1);
    print_figure("totRotEnergy", &e0.totRotEnergy, &e1.totRotEnergy, 1);
    print_figure("totOrbAngMomPntN_N", e0.totOrbAngMomPntN_N, e1.totOrbAngMomPntN_N, 3);
    print_figure("totRotAngMomPntC_N", e0.totRotAngMomPntC_N, e1.totRotAngMomPntC_N, 3);
    printf("\"steps\": %ld, \"wall_s\": %.6g, ", sim.steps, wall);
    print_list("sigma_BR", sigma_BR, 3, ", ");
    printf("\"attitude_error_deg\": {\"final\": %.17g, \"peak\": %.17g}, ", final_err,
           final_err > peak_err ? final_err : peak_err);
    printf("\"peak_gimbal_torque\": %.17g, \"peak_wheel_torque\": %.17g, \"peak_gammaDot\": %.17g, "
           "\"fsw_steps\": %ld}\n", peak_ug, peak_us, peak_gd, fsw.calls);
    return 0;
}
