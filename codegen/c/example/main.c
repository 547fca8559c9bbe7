/* Integrate the scenario of a `vscmg codegen SCENARIO.toml` output with the C API, no Python.
 *
 * The generated header holds the scenario's initial state, commands, step size and step count
 * (<NAME>_SCENARIO_*) and, for a vector build, its parameter vector. The program runs every step,
 * then prints the final state by group and the energy and angular momentum at the start and the
 * end, one "key = values" line each, with 17 significant digits.
 *
 * Build with the Makefile beside this file:  make GEN=DIR [NAME=vscmg]  (see its header).
 * MODEL (the generated name) and MODEL_UC (the same in upper case) select the generated header.
 */
#include <stdio.h>

#include "vscmg_api.h"
#include "vscmg_example_util.h" /* MODEL's generated header, K() and F() */

static void print_vec(const char *key, const vscmg_api_real *v, int n)
{
    int i;
    printf("%s =", key);
    for (i = 0; i < n; ++i) {
        printf(" %.17g", (double) v[i]);
    }
    printf("\n");
}

static void print_pair(const char *key, const vscmg_api_real *start, const vscmg_api_real *end, int n)
{
    int i;
    printf("%s.initial =", key);
    for (i = 0; i < n; ++i) {
        printf(" %.17g", (double) start[i]);
    }
    printf("\n%s.final =", key);
    for (i = 0; i < n; ++i) {
        printf(" %.17g", (double) end[i]);
    }
    printf("\n");
}

int main(void)
{
    const vscmg_api_model model = K(_MODEL);
    example_memory m;
    vscmg_api_work work = EXAMPLE_WORK(m);
    vscmg_api_sim sim;
    vscmg_api_figures e0, e1;
    vscmg_api_view v;
    int rc;

    rc = vscmg_api_init(&sim, &model, SCENARIO_P, m.x, m.x_low, scenario.x0, work);
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_energy(&sim, &e0);
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_run(&sim, scenario.u, K(_SCENARIO_DT), K(_SCENARIO_STEPS));
    }
    if (rc == VSCMG_API_OK) {
        rc = vscmg_api_energy(&sim, &e1);
    }
    if (rc != VSCMG_API_OK) {
        fprintf(stderr, "%s: step %ld: %s\n", model.name, sim.steps, vscmg_api_strerror(rc));
        return 1;
    }
    v = vscmg_api_view_of(&sim);
    printf("model = %s\n", model.name);
    printf("precision = %s\n", model.is_float ? "float" : "double");
    printf("steps = %ld\n", sim.steps);
    printf("t = %.17g\n", (double) sim.t);
    print_vec("r_BN_N", v.r_BN_N, 3);
    print_vec("v_BN_N", v.v_BN_N, 3);
    print_vec("sigma_BN", v.sigma_BN, 3);
    print_vec("omega_BN_B", v.omega_BN_B, 3);
    print_vec("gamma", v.gamma, model.n_devices);
    print_vec("gammaDot", v.gammaDot, model.n_devices);
    print_vec("Omega", v.Omega, model.n_devices);
    if (model.n_theta > 0) {
        print_vec("theta", v.theta, model.n_theta);
    } else {
        printf("theta = none (no device in a jitter mode)\n");
    }
    print_pair("totOrbEnergy", &e0.totOrbEnergy, &e1.totOrbEnergy, 1);
    print_pair("totRotEnergy", &e0.totRotEnergy, &e1.totRotEnergy, 1);
    print_pair("totOrbAngMomPntN_N", e0.totOrbAngMomPntN_N, e1.totOrbAngMomPntN_N, 3);
    print_pair("totRotAngMomPntC_N", e0.totRotAngMomPntC_N, e1.totRotAngMomPntC_N, 3);
    return 0;
}
