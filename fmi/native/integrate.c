/* Adaptive integration of any FMI 2.0 Model-Exchange FMU in compiled code: the
 * Dormand-Prince 5(4) Runge-Kutta pair with error control, calling the FMU through its
 * own fmi2 function pointers, so no right-hand side goes through Python.
 *
 * Some inputs are controls given as a table over node times, linear between the nodes
 * or constant over each interval between them; the others are held at fixed values.
 * The integration stops exactly at every node (where a linear control has a kink and a
 * constant one jumps) and at every output time, so the right-hand side is smooth over
 * every step. */
#include "dopri5.h"
#include "fmi2FunctionTypes.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    fmi2Component component;
    fmi2SetTimeTYPE *set_time;
    fmi2SetContinuousStatesTYPE *set_states;
    fmi2SetRealTYPE *set_real;
    fmi2GetDerivativesTYPE *get_derivatives;
    int nx, nu, nc;
    const fmi2ValueReference *vr_inputs;
    const int *control_index; /* position of each control among the inputs */
    const double *inputs;     /* every input's value; the controls' are overwritten */
    int n_nodes;              /* control table: node times (n_nodes) */
    const double *t_nodes;
    const double *u_nodes;    /* (n_nodes x nc) for linear, ((n_nodes - 1) x nc) for constant control */
    int constant;
} IntegratorModel;

typedef struct {
    const IntegratorModel *m;
    double *u;        /* nu */
    int node;         /* the node interval of the current segment */
    long evaluations;
    char *message;
    int size;
} Rhs;

static void controls_at(Rhs *r, double t)
{
    const IntegratorModel *m = r->m;
    int c, k = r->node;
    for (c = 0; c < m->nc; c++) {
        double v;
        if (m->constant) {
            v = m->u_nodes[k * m->nc + c];
        } else {
            double t0 = m->t_nodes[k], t1 = m->t_nodes[k + 1], tau = (t - t0) / (t1 - t0);
            v = m->u_nodes[k * m->nc + c] * (1.0 - tau) + m->u_nodes[(k + 1) * m->nc + c] * tau;
        }
        r->u[m->control_index[c]] = v;
    }
}

static int rhs(void *context, double t, const double *x, double *f)
{
    Rhs *r = (Rhs *)context;
    const IntegratorModel *m = r->m;
    fmi2Status s;
    controls_at(r, t);
    r->evaluations++;
    if (m->set_time && (s = m->set_time(m->component, t)) > fmi2Warning) goto failed;
    if ((s = m->set_states(m->component, x, (size_t)m->nx)) > fmi2Warning) goto failed;
    if ((s = m->set_real(m->component, m->vr_inputs, (size_t)m->nu, r->u)) > fmi2Warning) goto failed;
    if ((s = m->get_derivatives(m->component, f, (size_t)m->nx)) > fmi2Warning) goto failed;
    return 0;
failed:
    snprintf(r->message, (size_t)r->size, "the model could not be evaluated at t = %.9g s", t);
    return (int)s;
}

/* From ta to tb (the control smooth in between), adapting the step; *h is the step to try. */
static int segment(Rhs *r, double ta, double tb, double *x, double *h, double rtol, const double *atol,
                   long max_steps, long *steps, Dopri5Work *w)
{
    const int nx = r->m->nx;
    double t = ta;
    int status;
    if ((status = rhs(r, t, x, w->k[0]))) return status;
    while (t < tb) {
        double step = fmin(*h, tb - t), norm;
        int last = step >= tb - t;
        if (++*steps > max_steps) {
            snprintf(r->message, (size_t)r->size, "more than %ld steps by t = %.9g s", max_steps, t);
            return (int)fmi2Error;
        }
        if ((status = dopri5_try(rhs, r, t, x, step, w))) return status;
        norm = dopri5_error_norm(nx, w->err, x, w->xs, rtol, atol);
        if (norm <= 1.0) {
            t = last ? tb : t + step;
            memcpy(x, w->xs, sizeof(double) * (size_t)nx);
            memcpy(w->k[0], w->k[6], sizeof(double) * (size_t)nx); /* first same as last */
        }
        *h = dopri5_next_step(step, norm);
        if (t < tb && *h < 1e-12 * fmax(1.0, fabs(t))) {
            snprintf(r->message, (size_t)r->size, "step size underflow at t = %.9g s", t);
            return (int)fmi2Error;
        }
    }
    return 0;
}

/* Integrates from t_out[0] (state x0) and writes the state at every output time in
 * x_out (n_out x nx). Returns 0, or the fmi2Status of the failure, named in message. */
int integrate(const IntegratorModel *m, const double *x0, int n_out, const double *t_out, double rtol,
              const double *atol, long max_steps, double *x_out, long *evaluations, char *message, int size)
{
    const int nx = m->nx;
    double *buf = calloc((size_t)nx * 10 + (size_t)m->nu, sizeof(double)), *x;
    Dopri5Work w;
    double t = t_out[0], h = 1e-3 * (t_out[n_out - 1] - t_out[0] + 1.0);
    long steps = 0;
    int o = 1, status = 0, i;
    Rhs r = {m, NULL, 0, 0, message, size};
    if (!buf) {
        snprintf(message, (size_t)size, "out of memory");
        return (int)fmi2Fatal;
    }
    w.nx = nx;
    for (i = 0; i < 7; i++) w.k[i] = buf + (size_t)i * nx;
    x = buf + 7 * (size_t)nx;
    w.xs = x + nx;
    w.err = w.xs + nx;
    r.u = w.err + nx;
    memcpy(r.u, m->inputs, sizeof(double) * (size_t)m->nu);
    memcpy(x, x0, sizeof(double) * (size_t)nx);
    memcpy(x_out, x0, sizeof(double) * (size_t)nx);
    while (o < n_out) {
        double next = t_out[o];
        while (r.node < m->n_nodes - 2 && m->t_nodes[r.node + 1] <= t) r.node++;
        if (r.node + 1 < m->n_nodes && m->t_nodes[r.node + 1] < next) next = m->t_nodes[r.node + 1];
        if (next > t && (status = segment(&r, t, next, x, &h, rtol, atol, max_steps, &steps, &w))) break;
        t = next;
        if (t >= t_out[o]) memcpy(x_out + (size_t)o++ * nx, x, sizeof(double) * (size_t)nx);
    }
    *evaluations = r.evaluations;
    free(buf);
    return status;
}
