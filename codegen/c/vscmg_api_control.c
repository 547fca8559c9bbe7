/* vscmg_api_control.c: see vscmg_api_control.h. C99; no allocation, no global or static data. */
#include "vscmg_api_control.h"

#include <stddef.h>

int vscmg_api_control_init(vscmg_api_controller *c, const vscmg_api_control *control, const vscmg_api_sim *sim,
                           vscmg_api_real *mem, int n_mem, vscmg_api_work work)
{
    int i, n;
    const vscmg_api_model *m;
    if (c == NULL || control == NULL || sim == NULL || sim->model == NULL || mem == NULL
        || control->fsw_chain == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    m = sim->model;
    n = control->n_devices;
    if (n != m->n_devices || control->steps_per_fsw < 1) {
        return VSCMG_API_ERR_CONTROL;
    }
    if (n_mem < control->mem || control->mem < 8 * n + 13 || work.arg == NULL || work.res == NULL
        || work.iw == NULL || work.w == NULL || work.n_arg < control->sz_arg || work.n_res < control->sz_res
        || work.n_iw < control->sz_iw || work.n_w < control->sz_w) {
        return VSCMG_API_ERR_WORK;
    }
    c->control = control;
    c->x_dev = mem;
    c->z = mem + 3 * n;
    c->z_next = c->z + 3;
    c->sigma_BR = c->z_next + 3;
    c->torqueRequestBody = c->sigma_BR + 3;
    c->u = c->torqueRequestBody + 3;
    c->gimbalRates = c->u + 2 * n;
    c->wheelAccels = c->gimbalRates + n;
    c->delta = c->wheelAccels + n;
    c->W_s = c->delta + 1;
    for (i = 0; i < control->mem; ++i) {
        mem[i] = 0;
    }
    for (i = 0; i < 3 * n; ++i) {
        c->x_dev[i] = sim->x[m->x.gamma + i];  /* gamma, gammaDot, Omega are contiguous */
    }
    c->calls = 0;
    c->work = work;
    return VSCMG_API_OK;
}

static int call_chain(vscmg_api_controller *c, const vscmg_api_sim *sim, const vscmg_api_real *dev,
                      vscmg_api_real dt_fb, int outputs)
{
    const vscmg_api_model *m = sim->model;
    vscmg_api_work *w = &c->work;
    int n = c->control->n_devices, i;
    w->arg[0] = sim->x + m->x.sigma_BN;
    w->arg[1] = sim->x + m->x.omega_BN_B;
    w->arg[2] = dev;
    w->arg[3] = dev + n;
    w->arg[4] = dev + 2 * n;
    w->arg[5] = c->z;
    w->arg[6] = &dt_fb;
    for (i = 0; i < 8; ++i) {
        w->res[i] = NULL;
    }
    w->res[1] = c->sigma_BR;
    if (outputs) {
        w->res[0] = c->z_next;
        w->res[2] = c->torqueRequestBody;
        w->res[3] = c->u;
        w->res[4] = c->gimbalRates;
        w->res[5] = c->wheelAccels;
        w->res[6] = c->delta;
        w->res[7] = c->W_s;
    }
    return c->control->fsw_chain(w->arg, w->res, w->iw, w->w, 0) == 0 ? VSCMG_API_OK : VSCMG_API_ERR_MODEL;
}

int vscmg_api_control_step(vscmg_api_controller *c, vscmg_api_sim *sim, long steps)
{
    const vscmg_api_control *k;
    const vscmg_api_model *m;
    const vscmg_api_real *dev;
    vscmg_api_real dt_fb;
    long j;
    int i, n, rc;
    if (c == NULL || c->control == NULL || sim == NULL || sim->model == NULL || steps < 0) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    k = c->control;
    m = sim->model;
    n = k->n_devices;
    /* mrpFeedback: priorTime == 0 means "first call", so a run from t = 0 integrates nothing twice */
    dt_fb = c->calls >= 2 ? k->fsw_dt_clock : 0;
    dev = k->synchronous ? sim->x + m->x.gamma : c->x_dev;
    rc = call_chain(c, sim, dev, dt_fb, 1);
    if (rc != VSCMG_API_OK) {
        return rc;
    }
    for (i = 0; i < 3; ++i) {
        c->z[i] = c->z_next[i];
    }
    c->calls += 1;
    for (j = 0; j < steps; ++j) {
        if (j == steps - 1) {
            for (i = 0; i < 3 * n; ++i) {
                c->x_dev[i] = sim->x[m->x.gamma + i];
            }
        }
        rc = vscmg_api_step(sim, c->u, k->dt);
        if (rc != VSCMG_API_OK) {
            return rc;
        }
    }
    if (steps == 0) {
        for (i = 0; i < 3 * n; ++i) {
            c->x_dev[i] = sim->x[m->x.gamma + i];
        }
    }
    return VSCMG_API_OK;
}

long vscmg_api_control_hold(const vscmg_api_control *control, long k, long total_steps)
{
    long m = control->steps_per_fsw, start, end;
    if (k < 0 || k > total_steps / m) {
        return -1;
    }
    if (control->fsw_first) {
        start = k * m - 1 > 0 ? k * m - 1 : 0;
        end = (k + 1) * m - 1;
    } else {
        start = k * m;
        end = (k + 1) * m;
    }
    return (end < total_steps ? end : total_steps) - start;
}

int vscmg_api_control_run(vscmg_api_controller *c, vscmg_api_sim *sim, long total_steps)
{
    long k, steps;
    int rc;
    if (c == NULL || c->control == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    for (k = 0; (steps = vscmg_api_control_hold(c->control, k, total_steps)) >= 0; ++k) {
        rc = vscmg_api_control_step(c, sim, steps);
        if (rc != VSCMG_API_OK) {
            return rc;
        }
    }
    return VSCMG_API_OK;
}

int vscmg_api_control_error(vscmg_api_controller *c, const vscmg_api_sim *sim, vscmg_api_real *sigma_BR)
{
    int i, rc;
    vscmg_api_real keep[3];
    if (c == NULL || c->control == NULL || sim == NULL || sigma_BR == NULL) {
        return VSCMG_API_ERR_ARGUMENT;
    }
    for (i = 0; i < 3; ++i) {
        keep[i] = c->sigma_BR[i];
    }
    rc = call_chain(c, sim, sim->x + sim->model->x.gamma, 0, 0);
    for (i = 0; i < 3; ++i) {
        sigma_BR[i] = c->sigma_BR[i];
        c->sigma_BR[i] = keep[i];
    }
    return rc;
}
