/* vscmg_api.c: see vscmg_api.h. C99; no allocation, no global or static data. */
#include "vscmg_api.h"

#include <math.h>
#include <stddef.h>

static int work_fits(const vscmg_api_model *m, const vscmg_api_work *w)
{
    return w->arg != NULL && w->res != NULL && w->iw != NULL && w->w != NULL && w->dx != NULL
        && w->n_arg >= m->sz_arg && w->n_res >= m->sz_res && w->n_iw >= m->sz_iw && w->n_w >= m->sz_w
        && w->n_dx >= m->nx;
}

int vscmg_api_init(vscmg_api_sim *sim, const vscmg_api_model *model, const vscmg_api_real *p,
                   vscmg_api_real *x, vscmg_api_real *x_low, const vscmg_api_real *x0, vscmg_api_work work)
{
    if (sim == NULL || model == NULL || x == NULL || x_low == NULL || x0 == NULL
        || model->rk4_increment == NULL || model->energy == NULL || (model->np > 0 && p == NULL)) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    if ((model->is_float != 0) != (sizeof(vscmg_api_real) == sizeof(float))) {
        return VSCMG_API_ERR_PRECISION;
    }
    if (!work_fits(model, &work)) {
        return VSCMG_API_ERR_WORK;
    }
    sim->model = model;
    sim->p = model->np > 0 ? p : NULL;
    sim->x = x;
    sim->x_low = x_low;
    sim->t = 0;
    sim->steps = 0;
    sim->work = work;
    return vscmg_api_set_state(sim, x0);
}

int vscmg_api_set_state(vscmg_api_sim *sim, const vscmg_api_real *x_new)
{
    int i;
    if (sim == NULL || sim->model == NULL || x_new == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    for (i = 0; i < sim->model->nx; ++i) {
        sim->x[i] = x_new[i];  /* x_new may be sim->x itself */
        sim->x_low[i] = 0;
    }
    return VSCMG_API_OK;
}

int vscmg_api_step(vscmg_api_sim *sim, const vscmg_api_real *u, vscmg_api_real dt)
{
    const vscmg_api_model *m;
    vscmg_api_work *w;
    vscmg_api_real *x, *lo, y, t;
    int i, s, switched;
    if (sim == NULL || sim->model == NULL || u == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    m = sim->model;
    w = &sim->work;
    x = sim->x;
    lo = sim->x_low;
    w->arg[0] = x;
    w->arg[1] = u;
    w->arg[2] = &dt;
    if (m->np > 0) {
        w->arg[3] = sim->p;  /* p is the last input of a vector build */
    }
    w->res[0] = w->dx;
    if (m->rk4_increment(w->arg, w->res, w->iw, w->w, 0) != 0) {
        return VSCMG_API_ERR_MODEL;
    }
    for (i = 0; i < m->nx; ++i) {
        if (!isfinite(w->dx[i])) {
            return VSCMG_API_ERR_NONFINITE;
        }
    }
    /* the step switched sigma_BN to its shadow set if it turned it to the opposite side */
    s = m->x.sigma_BN;
    switched = x[s] * (x[s] + w->dx[s]) + x[s + 1] * (x[s + 1] + w->dx[s + 1])
        + x[s + 2] * (x[s + 2] + w->dx[s + 2]) < 0;
    for (i = 0; i < m->nx; ++i) {
        if (switched && i >= s && i < s + 3) {
            x[i] += w->dx[i];  /* a new start: nothing to carry over */
            lo[i] = 0;
        } else {  /* Kahan: lo holds what the previous additions rounded away, sign flipped */
            y = w->dx[i] - lo[i];
            t = x[i] + y;
            lo[i] = (t - x[i]) - y;
            x[i] = t;
        }
    }
    sim->t += dt;
    sim->steps += 1;
    return VSCMG_API_OK;
}

int vscmg_api_run(vscmg_api_sim *sim, const vscmg_api_real *u, vscmg_api_real dt, long steps)
{
    long k;
    int rc;
    for (k = 0; k < steps; ++k) {
        rc = vscmg_api_step(sim, u, dt);
        if (rc != VSCMG_API_OK) {
            return rc;
        }
    }
    return VSCMG_API_OK;
}

int vscmg_api_energy(vscmg_api_sim *sim, vscmg_api_figures *out)
{
    const vscmg_api_model *m;
    vscmg_api_work *w;
    if (sim == NULL || sim->model == NULL || out == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    m = sim->model;
    w = &sim->work;
    w->arg[0] = sim->x;
    if (m->np > 0) {
        w->arg[1] = sim->p;
    }
    w->res[0] = &out->totOrbEnergy;
    w->res[1] = &out->totRotEnergy;
    w->res[2] = out->totOrbAngMomPntN_N;
    w->res[3] = out->totRotAngMomPntC_N;
    return m->energy(w->arg, w->res, w->iw, w->w, 0) == 0 ? VSCMG_API_OK : VSCMG_API_ERR_MODEL;
}

vscmg_api_view vscmg_api_view_of(const vscmg_api_sim *sim)
{
    const vscmg_api_real *x = sim->x;
    const vscmg_api_layout *l = &sim->model->x;
    vscmg_api_view v;
    v.r_BN_N = x + l->r_BN_N;
    v.v_BN_N = x + l->v_BN_N;
    v.sigma_BN = x + l->sigma_BN;
    v.omega_BN_B = x + l->omega_BN_B;
    v.gamma = x + l->gamma;
    v.gammaDot = x + l->gammaDot;
    v.Omega = x + l->Omega;
    v.theta = x + l->theta;
    return v;
}

const char *vscmg_api_strerror(int code)
{
    switch (code) {
    case VSCMG_API_OK: return "ok";
    case VSCMG_API_ERR_ARGUMENT: return "a required pointer is NULL (p is required by a vector build)";
    case VSCMG_API_ERR_WORK: return "a work array is shorter than the model needs (<NAME>_WORK_*)";
    case VSCMG_API_ERR_PRECISION: return "model precision differs from vscmg_api_real (VSCMG_API_REAL)";
    case VSCMG_API_ERR_MODEL: return "a generated function failed";
    case VSCMG_API_ERR_NONFINITE: return "the step produced NaN or inf; state unchanged";
    default: return "unknown error";
    }
}
