/* vscmg_example_util.h: the generated model a program built on a `vscmg codegen` output uses (the
 * examples, the target harness, the step benchmark). `vscmg codegen` writes it beside the C API.
 *
 * MODEL (the generated name, default vscmg) and MODEL_UC (the same in upper case) select the generated
 * header, included here; K(_NX) names its constants (VSCMG_NX), F(_rk4_step) its functions
 * (vscmg_rk4_step); it also holds the scenario the header bakes in and the API's memory for one
 * simulation. Compile with -DMODEL=<name> -DMODEL_UC=<NAME> and the generated folder on the include
 * path.
 */
#ifndef VSCMG_EXAMPLE_UTIL_H
#define VSCMG_EXAMPLE_UTIL_H

#ifndef MODEL
#define MODEL vscmg
#endif
#ifndef MODEL_UC
#define MODEL_UC VSCMG
#endif

#define STR_(s) #s
#define STR(s) STR_(s)
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define K(suffix) CAT(MODEL_UC, suffix) /* K(_NX) -> VSCMG_NX */
#define F(suffix) CAT(MODEL, suffix)    /* F(_rk4_step) -> vscmg_rk4_step */

#include "vscmg_api.h"
#include STR(MODEL.h)

/* The scenario baked into the generated header: its initial state and commands (scenario.x0,
 * scenario.u) and, for a vector build, its parameter vector (SCENARIO_P: a null pointer for a baked
 * build). */
static const struct {
    vscmg_api_real x0[K(_NX)];
    vscmg_api_real u[K(_NU)];
} scenario = { K(_SCENARIO_X0), K(_SCENARIO_U) };
#if K(_NP) > 0
static const vscmg_api_real scenario_p[K(_NP)] = K(_SCENARIO_P);
#define SCENARIO_P scenario_p
#else
#define SCENARIO_P ((const vscmg_api_real *) 0)
#endif

/* The C API's memory for one simulation: the work arrays, sized by the generated header, and the
 * state's two arrays (x and its compensation x_low). EXAMPLE_WORK(m) is its vscmg_api_work. */
typedef struct {
    const vscmg_api_real *arg[K(_WORK_ARG)];
    vscmg_api_real *res[K(_WORK_RES)];
    vscmg_api_int iw[K(_WORK_IW)];
    vscmg_api_real w[K(_WORK_W)];
    vscmg_api_real dx[K(_NX)], x[K(_NX)], x_low[K(_NX)];
} example_memory;
#define EXAMPLE_WORK(m) VSCMG_API_WORK((m).arg, (m).res, (m).iw, (m).w, (m).dx)

#endif /* VSCMG_EXAMPLE_UTIL_H */
