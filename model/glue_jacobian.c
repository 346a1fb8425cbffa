/* Directional derivatives for every FMI front (glue.h), with the Jacobian kept at the
 * current point (see JacobianState): products J v, columns, and the entries an adjoint
 * v^T J is made of, all from the adapter's exact forward-mode derivatives. */
#include "glue.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

unsigned known_vr(int k) { return (unsigned)(k < NX ? VR_STATES + k : VR_INPUTS + (k - NX)); }

int is_known(unsigned vr) { return REAL_VARS[vr].kind == KIND_STATE || REAL_VARS[vr].kind == KIND_INPUT; }

int known_index(unsigned vr)
{
    return REAL_VARS[vr].kind == KIND_STATE ? (int)(vr - VR_STATES) : NX + (int)(vr - VR_INPUTS);
}

/* The columns and the adapter's workspace, allocated for the first Jacobian. */
static int have_columns(Instance *c)
{
    Jacobian *j = &c->jacobian;
    size_t work = adapter_jacobian_workspace();
    if (!j->columns) j->columns = (double (*)[N_REALS])c->host.allocate(c, N_KNOWNS, sizeof *j->columns);
    if (!j->workspace) j->workspace = c->host.allocate(c, 1, work > 0 ? work : 1);
    return j->columns && j->workspace;
}

/* The adapter's Jacobian at the current point. Should it fail, or give a result that
 * is not finite, or the tunables set since the last check disagree, the directions at this
 * point are left to single evaluations, which report why. */
static void compute_jacobian(Instance *c)
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    Jacobian *j = &c->jacobian;
    int k;
    j->state = JACOBIAN_FAILED;
    if (tunables_problem(c) || !have_columns(c)) return; /* update() reports a problem of the tunables */
    if (adapter_jacobian(&c->data.v, c->data.time, j->columns, j->workspace, why) != ADAPTER_OK) return;
    if (not_finite(c->data.v.r, why, sizeof why)) return;
    for (k = 0; k < N_KNOWNS; k++)
        if (not_finite(j->columns[k], why, sizeof why)) return;
    c->data.valid = 1;
    j->state = JACOBIAN_KNOWN;
}

/* The directional derivative of the unknown at vr along the seeds (one per known), from
 * the columns: column * seed summed over the seeded knowns in column order, so that a
 * unit seed on one known gives its column bit for bit. */
static double from_columns(const Jacobian *j, const double *seed, const int *seeded, int n_seeded, unsigned vr)
{
    double sum = 0.0;
    int i;
    for (i = 0; i < n_seeded; i++) {
        double term = j->columns[seeded[i]][vr] * seed[seeded[i]];
        sum = i == 0 ? term : sum + term;
    }
    return sum;
}

/* The directional derivatives of the unknowns (a state or an input: its seed); for a seed
 * on one known, its column times the seed. */
static void products(const Jacobian *j, const double *seed, const unsigned unknown[], size_t n, double value[])
{
    int seeded[N_KNOWNS], n_seeded = 0, k;
    size_t i;
    for (k = 0; k < N_KNOWNS; k++)
        if (seed[k] != 0.0) seeded[n_seeded++] = k;
    for (i = 0; i < n; i++) {
        unsigned vr = unknown[i];
        value[i] = is_known(vr) ? seed[known_index(vr)] : from_columns(j, seed, seeded, n_seeded, vr);
    }
}

/* The column of known k for the unknowns, as products() gives it for a unit seed (a
 * column times 1.0 is the column). */
static void column_of(const Instance *c, int k, const unsigned unknown[], size_t n, double value[])
{
    const double *col = c->jacobian.columns[k];
    const unsigned known = known_vr(k);
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned vr = unknown[i];
        value[i] = is_known(vr) ? (vr == known ? 1.0 : 0.0) : col[vr];
    }
}

/* One evaluation along the seeds, which gives the directional derivatives of the
 * derivatives and outputs. */
static Status evaluate_along(Instance *c, const double *seed, const unsigned unknown[], size_t n, double value[])
{
    char why[ADAPTER_MESSAGE_SIZE] = "";
    double direction[N_REALS] = {0}; /* laid out like the Real variables, seeds at the knowns */
    AdapterStatus s;
    size_t i;
    int k;
    for (k = 0; k < N_KNOWNS; k++) direction[known_vr(k)] = seed[k];
    s = adapter_evaluate(&c->data.v, c->data.time, direction, why);
    if (s != ADAPTER_OK) return refused(c, s, why);
    if (not_finite(c->data.v.r, why, sizeof why)) return discard(c, "%s", why);
    c->data.valid = 1;
    if (c->jacobian.state == JACOBIAN_UNASKED) c->jacobian.state = JACOBIAN_ASKED;
    for (i = 0; i < n; i++) value[i] = direction[unknown[i]];
    return GLUE_OK;
}

/* Directional derivatives that are not finite (the seeds or the state too large) are
 * outside the model's domain. */
static Status finite_products(Instance *c, const char *function, Status status, const unsigned unknown[], size_t n,
                              const double value[])
{
    size_t i;
    if (status != GLUE_OK) return status;
    for (i = 0; i < n; i++)
        if (!isfinite(value[i]))
            return discard(c, "%s: the directional derivative of %s = %g is not finite", function,
                           REAL_VARS[unknown[i]].name, value[i]);
    return GLUE_OK;
}

/* The first call at a point is one evaluation along its seeds, unless it asks a column;
 * from the second call, or a column, on, they come from the Jacobian there. */
static Status products_at_point(Instance *c, const double seed[N_KNOWNS], int column, const unsigned unknown[],
                                size_t n, double value[])
{
    if (column >= 0) {
        if (c->jacobian.state == JACOBIAN_UNASKED || c->jacobian.state == JACOBIAN_ASKED) compute_jacobian(c);
        if (c->jacobian.state == JACOBIAN_KNOWN) {
            column_of(c, column, unknown, n, value);
            return GLUE_OK;
        }
    }
    if (c->jacobian.state == JACOBIAN_ASKED) compute_jacobian(c);
    if (c->jacobian.state == JACOBIAN_KNOWN) {
        products(&c->jacobian, seed, unknown, n, value);
        return GLUE_OK;
    }
    return evaluate_along(c, seed, unknown, n, value);
}

Status directional_derivative(Instance *c, const char *function, const double seed[N_KNOWNS], int column,
                              const unsigned unknown[], size_t n, double value[])
{
    return finite_products(c, function, products_at_point(c, seed, column, unknown, n, value), unknown, n, value);
}

Status jacobian_entries(Instance *c, const char *function, const unsigned unknown[], size_t n_unknown,
                        const unsigned known[], size_t n_known, double J[])
{
    double seed[N_KNOWNS], column[N_REALS];
    size_t i, k;
    for (k = 0; k < n_known; k++) {
        const int index = known_index(known[k]);
        Status s;
        memset(seed, 0, sizeof seed);
        seed[index] = 1.0;
        s = directional_derivative(c, function, seed, index, unknown, n_unknown, column);
        if (s != GLUE_OK) return s;
        for (i = 0; i < n_unknown; i++) J[i * n_known + k] = column[i];
    }
    return GLUE_OK;
}
