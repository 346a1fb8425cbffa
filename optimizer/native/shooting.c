/* One shooting interval of any FMI 2.0 Model-Exchange FMU, integrated in compiled code:
 * fixed-step RK4 with its exact forward sensitivities, the same method as
 * optimizer/shooting.py, calling the FMU through its own function pointers.
 *
 * At every RK4 stage the Jacobian of the derivatives (and, at step ends, of the
 * signals) with respect to the states and the controls comes from one
 * fmi2GetDirectionalDerivative call per known with a unit seed, or, for an FMU
 * without directional derivatives, from central differences of fmi2GetDerivatives
 * and fmi2GetReal. The controls are linear over the interval from u_a to u_b.
 * Sensitivities are with respect to z = (x0, u_a, u_b, h), h the interval's length.
 * Matrices are row-major. */
#include "shooting.h"
#include "vector_clones.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FD_STEP 1e-6 /* central-difference step, relative to max(1, |value|) */

/* Work arrays for one stage evaluation. */
typedef struct {
    double *f;   /* nx: derivatives */
    double *A;   /* nx x nx */
    double *B;   /* nx x nc */
    double *y;   /* ns: signals */
    double *C;   /* ns x nx */
    double *D;   /* ns x nc */
    double *col; /* nx + ns: one Jacobian column */
    double *fp, *fm, *yp, *ym, *xp; /* finite differences */
    double *u;   /* nu: inputs */
    double *xs, *k_prev, *ksum;          /* nx: RK4 stage state, last stage slope, weighted slopes */
    double *dXs, *dk, *dk_prev, *dksum;  /* nx x nz: their sensitivities */
    fmi2ValueReference *unknowns; /* derivatives then signals */
} Work;

static int fail(const ShootingModel *m, fmi2Status s, const char *call, char *message, int size)
{
    (void)m;
    if (message && size > 0) snprintf(message, (size_t)size, "%s returned status %d", call, (int)s);
    return (int)s;
}

#define CALL(expr, name)                                                    \
    do {                                                                    \
        fmi2Status s_ = (expr);                                             \
        if (s_ > fmi2Warning) return fail(m, s_, name, message, size);      \
    } while (0)

static int set_point(const ShootingModel *m, const double *x, const double *u, char *message, int size)
{
    CALL(m->set_states(m->component, x, (size_t)m->nx), "fmi2SetContinuousStates");
    CALL(m->set_real(m->component, m->vr_inputs, (size_t)m->nu, u), "fmi2SetReal");
    return 0;
}

/* f, and the signals y when want; at the point set last. */
static int values(const ShootingModel *m, double *f, double *y, int want, char *message, int size)
{
    CALL(m->get_derivatives(m->component, f, (size_t)m->nx), "fmi2GetDerivatives");
    if (want && m->ns) CALL(m->get_real(m->component, m->vr_signals, (size_t)m->ns, y), "fmi2GetReal");
    return 0;
}

/* Column k of d(f, y)/d(known k) by central differences around (x, u). */
static int fd_column(const ShootingModel *m, Work *w, const double *x, int k, int want, char *message,
                     int size)
{
    int i, r, nx = m->nx, ns = want ? m->ns : 0;
    int is_state = k < nx;
    double v = is_state ? x[k] : w->u[m->control_index[k - nx]];
    double h = FD_STEP * (fabs(v) > 1.0 ? fabs(v) : 1.0);
    for (i = 0; i < 2; i++) {
        double *f = i == 0 ? w->fp : w->fm, *y = i == 0 ? w->yp : w->ym;
        double shifted = i == 0 ? v + h : v - h;
        memcpy(w->xp, x, sizeof(double) * (size_t)nx);
        if (is_state) w->xp[k] = shifted;
        else w->u[m->control_index[k - nx]] = shifted;
        if ((r = set_point(m, w->xp, w->u, message, size))) return r;
        if ((r = values(m, f, y, want, message, size))) return r;
    }
    if (!is_state) w->u[m->control_index[k - nx]] = v;
    for (i = 0; i < nx; i++) w->col[i] = (w->fp[i] - w->fm[i]) / (2.0 * h);
    for (i = 0; i < ns; i++) w->col[nx + i] = (w->yp[i] - w->ym[i]) / (2.0 * h);
    return 0;
}

/* f, A, B (and y, C, D when want) at (x, u). */
static int jacobian(const ShootingModel *m, Work *w, const double *x, int want, char *message, int size)
{
    const int nx = m->nx, nc = m->nc, ns = want ? m->ns : 0, nun = nx + ns;
    const fmi2Real one = 1.0;
    int k, i, r;
    if ((r = set_point(m, x, w->u, message, size))) return r;
    /* with directional derivatives the values come after them: the FMU has them from its
     * Jacobian pass then, where asking first would cost an evaluation of its own */
    if (m->fd && (r = values(m, w->f, w->y, want, message, size))) return r;
    for (k = 0; k < nx + nc; k++) {
        if (m->fd) {
            if ((r = fd_column(m, w, x, k, want, message, size))) return r;
        } else {
            fmi2ValueReference known = k < nx ? m->vr_states[k] : m->vr_inputs[m->control_index[k - nx]];
            CALL(m->get_dd(m->component, w->unknowns, (size_t)nun, &known, 1, &one, w->col),
                 "fmi2GetDirectionalDerivative");
        }
        for (i = 0; i < nx; i++) {
            if (k < nx) w->A[i * nx + k] = w->col[i];
            else w->B[i * nc + (k - nx)] = w->col[i];
        }
        for (i = 0; i < ns; i++) {
            if (k < nx) w->C[i * nx + k] = w->col[nx + i];
            else w->D[i * nc + (k - nx)] = w->col[nx + i];
        }
    }
    if (m->fd && (r = set_point(m, x, w->u, message, size))) return r; /* leave the FMU at the point */
    if (!m->fd && (r = values(m, w->f, w->y, want, message, size))) return r;
    return 0;
}

/* out (rows x nz) = M (rows x nx) * X (nx x nz) + K (rows x nc) * dU(tau), where dU is the
 * derivative of the controls at tau wrt z: (1 - tau) on u_a's columns, tau on u_b's. */
VECTOR_CLONES static void propagate_sensitivity(int rows, int nx, int nc, int nz, const double *M, const double *X,
                                  const double *K, double tau, double *out)
{
    int i, j, l;
    for (i = 0; i < rows; i++) {
        double *o = out + (size_t)i * nz;
        memset(o, 0, sizeof(double) * (size_t)nz);
        for (l = 0; l < nx; l++) {
            const double a = M[i * nx + l];
            const double *x = X + (size_t)l * nz;
            if (a == 0.0) continue; /* a model's Jacobian is mostly zeros (kinematic rows) */
            for (j = 0; j < nz; j++) o[j] += a * x[j];
        }
        for (l = 0; l < nc; l++) {
            out[i * nz + nx + l] += K[i * nc + l] * (1.0 - tau);
            out[i * nz + nx + nc + l] += K[i * nc + l] * tau;
        }
    }
}

static void set_controls(const ShootingModel *m, Work *w, const double *ua, const double *ub, double tau)
{
    int c;
    for (c = 0; c < m->nc; c++) w->u[m->control_index[c]] = ua[c] * (1.0 - tau) + ub[c] * tau;
}

static Work *work_new(const ShootingModel *m)
{
    const size_t nx = (size_t)m->nx, nc = (size_t)m->nc, ns = (size_t)m->ns, nu = (size_t)m->nu;
    const size_t nz = nx + 2 * nc + 1;
    size_t k, total = nx + nx * nx + nx * nc + ns + ns * nx + ns * nc + (nx + ns) + 4 * (nx + ns) + nx + nu
                      + 3 * nx + 4 * nx * nz;
    Work *w = calloc(1, sizeof(Work));
    double *p = calloc(total, sizeof(double));
    fmi2ValueReference *unknowns = calloc(nx + ns, sizeof(fmi2ValueReference));
    if (!w || !p || !unknowns) {
        free(w);
        free(p);
        free(unknowns);
        return NULL;
    }
    w->f = p; p += nx;
    w->A = p; p += nx * nx;
    w->B = p; p += nx * nc;
    w->y = p; p += ns;
    w->C = p; p += ns * nx;
    w->D = p; p += ns * nc;
    w->col = p; p += nx + ns;
    w->fp = p; p += nx + ns;
    w->fm = p; p += nx + ns;
    w->yp = p; p += nx + ns;
    w->ym = p; p += nx + ns;
    w->xp = p; p += nx;
    w->u = p; p += nu;
    w->xs = p; p += nx;
    w->k_prev = p; p += nx;
    w->ksum = p; p += nx;
    w->dXs = p; p += nx * nz;
    w->dk = p; p += nx * nz;
    w->dk_prev = p; p += nx * nz;
    w->dksum = p;
    memcpy(w->u, m->inputs, sizeof(double) * nu);
    for (k = 0; k < nx; k++) unknowns[k] = m->vr_derivatives[k];
    for (k = 0; k < ns; k++) unknowns[nx + k] = m->vr_signals[k];
    w->unknowns = unknowns;
    return w;
}

static void work_free(Work *w)
{
    if (!w) return;
    free(w->f);
    free(w->unknowns);
    free(w);
}

/* Signals and their sensitivities at a step end: y and C X + D dU(tau). */
static void store_signals(const ShootingModel *m, const Work *w, const double *X, double tau, int nz,
                          double *sig, double *dsig)
{
    memcpy(sig, w->y, sizeof(double) * (size_t)m->ns);
    propagate_sensitivity(m->ns, m->nx, m->nc, nz, w->C, X, w->D, tau, dsig);
}

/* f (and y when want) at (x, u), with A, B (C, D) when sens. */
static int stage(const ShootingModel *m, Work *w, const double *x, int want, int sens, char *message, int size)
{
    int r;
    if (sens) return jacobian(m, w, x, want, message, size);
    if ((r = set_point(m, x, w->u, message, size))) return r;
    return values(m, w->f, w->y, want, message, size);
}

/* One interval; X and dsig (the sensitivities) are written only when sens. The states
 * take the same arithmetic either way, so x and sig do not depend on sens. */
static int integrate(const ShootingModel *m, Work *w, const double *x0, const double *ua, const double *ub,
                     double h, int steps, int sens, double *x, double *X, double *sig, double *dsig,
                     char *message, int size)
{
    static const double weights[4] = {1.0, 2.0, 2.0, 1.0}, cs[4] = {0.0, 0.5, 0.5, 1.0};
    const int nx = m->nx, nz = nx + 2 * m->nc + 1, ns = m->ns;
    const double dt = h / steps, ddt = dt / h;
    const size_t sx = sizeof(double) * (size_t)nx, sX = sx * (size_t)nz;
    double *xs = w->xs, *dXs = w->dXs, *k_prev = w->k_prev, *dk = w->dk, *dk_prev = w->dk_prev;
    double *ksum = w->ksum, *dksum = w->dksum;
    int j, s, i, c, r;
    memcpy(x, x0, sx);
    if (sens) {
        memset(X, 0, sX);
        for (i = 0; i < nx; i++) X[i * nz + i] = 1.0;
    }
    for (j = 0; j < steps; j++) {
        double tau0 = (double)j / steps;
        double taus[4] = {tau0, tau0 + 0.5 / steps, tau0 + 0.5 / steps, tau0 + 1.0 / steps};
        memset(ksum, 0, sx);
        if (sens) memset(dksum, 0, sX);
        for (s = 0; s < 4; s++) {
            int want = s == 0 && ns > 0;
            for (i = 0; i < nx; i++) xs[i] = s == 0 ? x[i] : x[i] + cs[s] * dt * k_prev[i];
            if (sens && s == 0) memcpy(dXs, X, sX);
            if (sens && s > 0) {
                for (i = 0; i < nx; i++) {
                    for (c = 0; c < nz - 1; c++) dXs[i * nz + c] = X[i * nz + c] + cs[s] * (dt * dk_prev[i * nz + c]);
                    c = nz - 1; /* the step length depends on T */
                    dXs[i * nz + c] = X[i * nz + c] + cs[s] * (dt * dk_prev[i * nz + c] + k_prev[i] * ddt);
                }
            }
            set_controls(m, w, ua, ub, taus[s]);
            if ((r = stage(m, w, xs, want, sens, message, size))) return r;
            if (want) memcpy(sig + (size_t)j * ns, w->y, sizeof(double) * (size_t)ns);
            if (want && sens) store_signals(m, w, dXs, taus[s], nz, sig + (size_t)j * ns, dsig + (size_t)j * ns * nz);
            if (sens) {
                propagate_sensitivity(nx, nx, m->nc, nz, w->A, dXs, w->B, taus[s], dk);
                for (i = 0; i < nx * nz; i++) dksum[i] += weights[s] * dk[i];
                memcpy(dk_prev, dk, sX);
            }
            for (i = 0; i < nx; i++) {
                ksum[i] += weights[s] * w->f[i];
                k_prev[i] = w->f[i];
            }
        }
        for (i = 0; i < nx; i++) x[i] = x[i] + dt / 6.0 * ksum[i];
        if (sens) {
            for (i = 0; i < nx; i++) {
                for (c = 0; c < nz; c++) X[i * nz + c] = X[i * nz + c] + dt / 6.0 * dksum[i * nz + c];
                X[i * nz + nz - 1] += ksum[i] / 6.0 * ddt;
            }
        }
    }
    if (ns) {
        set_controls(m, w, ua, ub, 1.0);
        if ((r = stage(m, w, x, 1, sens, message, size))) return r;
        memcpy(sig + (size_t)steps * ns, w->y, sizeof(double) * (size_t)ns);
        if (sens) store_signals(m, w, X, 1.0, nz, sig + (size_t)steps * ns, dsig + (size_t)steps * ns * nz);
    }
    return 0;
}

int shooting_integrate(const ShootingModel *m, int count, const double *x0, const double *ua, const double *ub,
                       const double *h, int steps, int sens, double *x_end, double *dx_end, double *sig,
                       double *dsig, char *message, int size)
{
    const size_t nx = (size_t)m->nx, nc = (size_t)m->nc, nz = nx + 2 * nc + 1;
    const size_t per_sig = (size_t)(steps + 1) * (size_t)m->ns;
    Work *w = work_new(m);
    int i, r = 0;
    if (!w) return fail(m, fmi2Fatal, "allocation", message, size);
    for (i = 0; i < count && !r; i++) {
        r = integrate(m, w, x0 + i * nx, ua + i * nc, ub + i * nc, h[i], steps, sens, x_end + i * nx,
                      sens ? dx_end + i * nx * nz : NULL, sig + i * per_sig, sens ? dsig + i * per_sig * nz : NULL,
                      message, size);
        if (r) {
            char detail[64];
            snprintf(detail, sizeof detail, " (interval %d of %d)", i + 1, count);
            strncat(message, detail, (size_t)size - strlen(message) - 1);
        }
    }
    work_free(w);
    return r;
}

int shooting_signals(const ShootingModel *m, int count, const double *x, const double *uc, int sens, double *y,
                     double *C, double *D, char *message, int size)
{
    const size_t nx = (size_t)m->nx, nc = (size_t)m->nc, ns = (size_t)m->ns;
    Work *w = work_new(m);
    int i, r = 0;
    if (!w) return fail(m, fmi2Fatal, "allocation", message, size);
    for (i = 0; i < count && !r; i++) {
        set_controls(m, w, uc + i * nc, uc + i * nc, 0.0);
        r = stage(m, w, x + i * nx, 1, sens, message, size);
        if (r) break;
        memcpy(y + i * ns, w->y, sizeof(double) * ns);
        if (sens) {
            memcpy(C + i * ns * nx, w->C, sizeof(double) * ns * nx);
            memcpy(D + i * ns * nc, w->D, sizeof(double) * ns * nc);
        }
    }
    work_free(w);
    return r;
}
