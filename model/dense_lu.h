/* LU solve with partial pivoting of a small dense system A z = b (A: m rows of `stride`
 * doubles, overwritten; b -> z), for the models' equilibrium Newton steps.
 * Returns 0 if A is singular. */
#ifndef TOWCABLE_DENSE_LU_H
#define TOWCABLE_DENSE_LU_H

#include <math.h>

static inline int dense_lu_solve(int m, int stride, double *A, double *b)
{
#define A_(i, j) A[(i) * stride + (j)]
    int i, j, k;
    for (k = 0; k < m; k++) {
        int piv = k;
        for (i = k + 1; i < m; i++) if (fabs(A_(i, k)) > fabs(A_(piv, k))) piv = i;
        if (A_(piv, k) == 0.0) return 0;
        if (piv != k) {
            double t;
            for (j = 0; j < m; j++) { t = A_(k, j); A_(k, j) = A_(piv, j); A_(piv, j) = t; }
            t = b[k]; b[k] = b[piv]; b[piv] = t;
        }
        for (i = k + 1; i < m; i++) {
            double f = A_(i, k) / A_(k, k);
            for (j = k; j < m; j++) A_(i, j) -= f * A_(k, j);
            b[i] -= f * b[k];
        }
    }
    for (i = m - 1; i >= 0; i--) {
        for (j = i + 1; j < m; j++) b[i] -= A_(i, j) * b[j];
        b[i] /= A_(i, i);
    }
    return 1;
#undef A_
}

#endif
