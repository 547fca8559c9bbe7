/* vscmg_api_mpc.c: see vscmg_api_mpc.h. C99; no allocation, no global or static data, no I/O. */
#include "vscmg_api_mpc.h"

#include <math.h>
#include <stddef.h>

#define STEP_INPUTS 5
#define STEP_OUTPUTS 12

static int finite_vector(const vscmg_api_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

int vscmg_api_mpc_bind(vscmg_api_mpc_memory *mem, const vscmg_api_mpc *mpc, vscmg_api_real *reals, int n_reals,
                       vscmg_api_work work)
{
    int nX, nU, nY;
    if (mem == NULL || mpc == NULL || reals == NULL || mpc->step == NULL || mpc->warm_up == NULL
        || mpc->state_index == NULL || mpc->nx < 1 || mpc->nu < 1 || mpc->N < 1 || mpc->ny < 0) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    nX = mpc->nx * (mpc->N + 1);
    nU = mpc->nu * mpc->N;
    nY = mpc->ny * (mpc->N + 1);
    if (mpc->mem < 2 * (nX + nU + nY) || n_reals < mpc->mem || work.arg == NULL || work.res == NULL
        || work.iw == NULL || work.w == NULL || work.n_arg < mpc->sz_arg || work.n_res < mpc->sz_res
        || work.n_iw < mpc->sz_iw || work.n_w < mpc->sz_w || mpc->sz_arg < STEP_INPUTS
        || mpc->sz_res < STEP_OUTPUTS) {
        return VSCMG_API_ERR_WORK;
    }
    mem->mpc = mpc;
    mem->X = reals;
    mem->U = mem->X + nX;
    mem->Y = mem->U + nU;
    mem->X_next = mem->Y + nY;
    mem->U_next = mem->X_next + nX;
    mem->Y_next = mem->U_next + nU;
    mem->calls = 0;
    mem->fallbacks = 0;
    mem->ready = 0;
    mem->work = work;
    return VSCMG_API_OK;
}

int vscmg_api_mpc_init(vscmg_api_mpc_memory *mem, const vscmg_api_real *x0)
{
    vscmg_api_work *w;
    int i, nX, nU, nY;
    if (mem == NULL || mem->mpc == NULL || x0 == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    if (!finite_vector(x0, mem->mpc->nx)) {
        return VSCMG_API_ERR_NONFINITE;
    }
    w = &mem->work;
    w->arg[0] = x0;
    w->res[0] = mem->X_next;
    w->res[1] = mem->U_next;
    w->res[2] = mem->Y_next;
    if (mem->mpc->warm_up(w->arg, w->res, w->iw, w->w, 0) != 0) {
        return VSCMG_API_ERR_MODEL;
    }
    /* the plan is replaced only once the warm-up has succeeded */
    nX = mem->mpc->nx * (mem->mpc->N + 1);
    nU = mem->mpc->nu * mem->mpc->N;
    nY = mem->mpc->ny * (mem->mpc->N + 1);
    for (i = 0; i < nX; ++i) {
        mem->X[i] = mem->X_next[i];
    }
    for (i = 0; i < nU; ++i) {
        mem->U[i] = mem->U_next[i];
    }
    for (i = 0; i < nY; ++i) {
        mem->Y[i] = mem->Y_next[i];
    }
    mem->calls = 0;
    mem->fallbacks = 0;
    mem->ready = 1;
    return VSCMG_API_OK;
}

int vscmg_api_mpc_init_plan(vscmg_api_mpc_memory *mem, const vscmg_api_real *X, const vscmg_api_real *U,
                            const vscmg_api_real *Y)
{
    int i, nX, nU, nY;
    if (mem == NULL || mem->mpc == NULL || X == NULL || U == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    nX = mem->mpc->nx * (mem->mpc->N + 1);
    nU = mem->mpc->nu * mem->mpc->N;
    nY = mem->mpc->ny * (mem->mpc->N + 1);
    if (!finite_vector(X, nX) || !finite_vector(U, nU) || (Y != NULL && !finite_vector(Y, nY))) {
        return VSCMG_API_ERR_NONFINITE;
    }
    for (i = 0; i < nX; ++i) {
        mem->X[i] = X[i];
    }
    for (i = 0; i < nU; ++i) {
        mem->U[i] = U[i];
    }
    for (i = 0; i < nY; ++i) {
        mem->Y[i] = Y != NULL ? Y[i] : 0;
    }
    mem->calls = 0;
    mem->fallbacks = 0;
    mem->ready = 1;
    return VSCMG_API_OK;
}

int vscmg_api_mpc_step(vscmg_api_mpc_memory *mem, const vscmg_api_real *x, vscmg_api_real *u_out,
                       vscmg_api_mpc_info *info_out)
{
    const vscmg_api_mpc *mpc;
    vscmg_api_work *w;
    vscmg_api_real k, status, mu, infeasibility, cost, qp_iterations;
    int i, nX, nU, nY, code;
    if (mem == NULL || mem->mpc == NULL || x == NULL || u_out == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    if (!mem->ready) {
        return VSCMG_API_ERR_MPC;
    }
    mpc = mem->mpc;
    if (!finite_vector(x, mpc->nx)) {
        return VSCMG_API_ERR_NONFINITE;
    }
    nX = mpc->nx * (mpc->N + 1);
    nU = mpc->nu * mpc->N;
    nY = mpc->ny * (mpc->N + 1);
    w = &mem->work;
    k = (vscmg_api_real) mem->calls;
    w->arg[0] = x;
    w->arg[1] = mem->X;
    w->arg[2] = mem->U;
    w->arg[3] = &k;
    w->arg[4] = mem->Y;
    w->res[0] = u_out;
    w->res[1] = mem->X_next;
    w->res[2] = mem->U_next;
    w->res[3] = &status;
    w->res[4] = &mu;
    w->res[5] = &infeasibility;
    w->res[6] = &cost;
    w->res[7] = NULL; /* X_plan, U_plan: the unshifted plan, not kept */
    w->res[8] = NULL;
    w->res[9] = &qp_iterations;
    w->res[10] = mem->Y_next;
    w->res[11] = NULL; /* Y_plan, not kept */
    if (mpc->step(w->arg, w->res, w->iw, w->w, 0) != 0) {
        return VSCMG_API_ERR_MODEL;
    }
    for (i = 0; i < nX; ++i) {
        mem->X[i] = mem->X_next[i];
    }
    for (i = 0; i < nU; ++i) {
        mem->U[i] = mem->U_next[i];
    }
    for (i = 0; i < nY; ++i) {
        mem->Y[i] = mem->Y_next[i];
    }
    code = status >= 2 ? VSCMG_API_MPC_FALLBACK : (status >= 1 ? VSCMG_API_MPC_ITERATION_CAP : VSCMG_API_MPC_CONVERGED);
    mem->calls += 1;
    if (code == VSCMG_API_MPC_FALLBACK) {
        mem->fallbacks += 1;
    }
    if (info_out != NULL) {
        info_out->status = code;
        info_out->mu = mu;
        info_out->infeasibility = infeasibility;
        info_out->cost = cost;
        info_out->qp_iterations = (int) qp_iterations;
        info_out->calls = mem->calls;
        info_out->fallbacks = mem->fallbacks;
    }
    return VSCMG_API_OK;
}

int vscmg_api_mpc_sample(const vscmg_api_mpc *mpc, const vscmg_api_real *x_model, vscmg_api_real *x)
{
    int i, j;
    if (mpc == NULL || mpc->state_index == NULL || x_model == NULL || x == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    for (i = 0; i < mpc->nx; ++i) {
        j = mpc->state_index[i];
        if (j < 0 || j >= mpc->model_nx) {
            return VSCMG_API_ERR_ARGUMENT;
        }
        x[i] = x_model[j];
    }
    return VSCMG_API_OK;
}
