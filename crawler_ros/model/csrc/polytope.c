/* The stasis domain K = {T : -F+_j <= T_{j-1} - T_j <= F-_j}: legs that have reached a face. */
#include <math.h>

#include "solver.h"

/* Put on its face every leg not yet on one whose friction force F_j = T_{j-1} - T_j is on a
 * bound within `tol` (the forward bound first, as StasisDomain.active orders them). */
void cr_mark_faces(const cr_model *m, int *active, const double *tension, double tol)
{
    double prev = 0.0;
    for (int j = 0; j < m->n1; j++) {
        double nxt = (j < m->n) ? tension[j] : 0.0;
        if (!active[j]) {
            double f = prev - nxt;
            if (fabs(f - m->lower[j]) <= tol)
                active[j] = 1;
            else if (fabs(f - m->upper[j]) <= tol)
                active[j] = -1;
        }
        prev = nxt;
    }
}

/* Put on its face every leg whose friction force is on a bound (within snap_tol): contacts
 * that coincide in exact arithmetic arrive a few ulps apart in floating point. */
void cr_snap(const cr_model *m, int *active, const double *tension)
{
    cr_mark_faces(m, active, tension, m->snap_tol);
}

/* The first leg whose friction force lies outside its bounds by more than `tol`, or -1. */
int cr_outside(const cr_model *m, const double *tension, double tol)
{
    double prev = 0.0;
    for (int j = 0; j < m->n1; j++) {
        double nxt = (j < m->n) ? tension[j] : 0.0;
        double f = prev - nxt;
        if (f < m->lower[j] - tol || f > m->upper[j] + tol)
            return j;
        prev = nxt;
    }
    return -1;
}
