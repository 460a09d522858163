/* The period map's tangent (the saltations of orbit.h), its type, and small linear algebra. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "orbit.h"

#define FNV_OFFSET 14695981039346656037ull
#define FNV_PRIME 1099511628211ull

static uint64_t mix(uint64_t h, int64_t v)
{
    return (h ^ (uint64_t)v) * FNV_PRIME;
}

void cr_orbit_begin(struct cr_orbit *o, int tangent)
{
    int n = o->n;
    o->tangent = tangent;
    if (tangent) {
        memset(o->J, 0, sizeof(double) * (size_t)n * (size_t)n);
        for (int i = 0; i < n; i++)
            o->J[i * n + i] = 1.0;
    }
    o->pending = 0;
    o->contacts = 0;
    o->type = FNV_OFFSET;
    o->len = 0;
}

/* J += (v_plus - v_minus) u^T: the pending contact's jump, now that v_plus is known. */
static void jump(struct cr_orbit *o, const double *v_plus)
{
    int n = o->n;
    for (int i = 0; i < n; i++) {
        double dv = v_plus[i] - o->v_minus[i];
        if (dv == 0.0)
            continue;
        for (int c = 0; c < n; c++)
            o->J[i * n + c] += dv * o->u[c];
    }
    o->pending = 0;
}

/* A projection from the state's active set: the type records it, a pending jump resolves. */
void cr_orbit_projected(cr_solver *sv, const cr_motion *mo, int first_of_step)
{
    struct cr_orbit *o = sv->orbit;
    if (o->pending)
        jump(o, mo->tdot);
    uint64_t h = mix(o->type, first_of_step ? -2 : -3);
    for (int j = 0; j < sv->model.n1; j++)
        h = mix(h, sv->state.active[j]);
    o->type = h;
}

static cr_status keep_stretch(struct cr_orbit *o, int n1, const double *udot, double step)
{
    if (o->len == o->cap) {
        size_t cap = o->cap ? 2 * o->cap : 64;
        double *d = realloc(o->durations, cap * sizeof(double));
        if (d == NULL)
            return CR_NO_MEMORY;
        o->durations = d;
        int8_t *s = realloc(o->slips, cap * (size_t)n1);
        if (s == NULL)
            return CR_NO_MEMORY;
        o->slips = s;
        o->cap = cap;
    }
    o->durations[o->len] = step;
    int8_t *slip = o->slips + o->len * (size_t)n1;
    for (int j = 0; j < n1; j++)
        slip[j] = (int8_t)((udot[j] > 0.0) - (udot[j] < 0.0));
    o->len++;
    return CR_OK;
}

/* A stretch of `step` seconds; if it ends on a face, that contact's jump is pending. */
cr_status cr_orbit_stretch(cr_solver *sv, const cr_motion *mo, double step, int ends_on_face)
{
    struct cr_orbit *o = sv->orbit;
    const cr_model *m = &sv->model;
    int n = m->n;
    if (keep_stretch(o, m->n1, mo->udot, step) != CR_OK)
        return CR_NO_MEMORY;
    o->contacts += ends_on_face;
    if (!ends_on_face || !o->tangent)
        return CR_OK;
    int j = sv->walk_hits[0]; /* the face whose contact time ends the stretch */
    double w = mo->w[j];
    for (int c = 0; c < n; c++) { /* n_j . J with F_j = T_{j-1} - T_j */
        double row = (j >= 1 ? o->J[(j - 1) * n + c] : 0.0) - (j < n ? o->J[j * n + c] : 0.0);
        o->u[c] = row / w;
    }
    memcpy(o->v_minus, mo->tdot, sizeof(double) * (size_t)n);
    o->pending = 1;
    return CR_OK;
}

/* A contact at the very end of a step: the rate after it is the new face set's under the
 * same step's rate (the side where the contact comes first; the map is not smooth there). */
cr_status cr_orbit_contact_ends_step(cr_solver *sv, const double *rate)
{
    struct cr_orbit *o = sv->orbit;
    if (!o->tangent)
        return CR_OK;
    cr_status rc = cr_project(&sv->model, &sv->scratch, sv->state.active, rate, &o->after);
    if (rc == CR_OK)
        jump(o, o->after.tdot);
    return rc;
}

/* Slip events per period of the orbit: slip changes between its stretches, cyclically, over
 * the stretches that last longer than `vanish` (a stretch of round-off length is the edge of
 * the piece the iteration approached, not motion). */
long long cr_orbit_events(const struct cr_orbit *o, int n1, double vanish)
{
    long long count = 0;
    size_t last = o->len;
    while (last > 0 && !(o->durations[last - 1] > vanish))
        last--;
    if (last == 0)
        return 0;
    const int8_t *prev = o->slips + (last - 1) * (size_t)n1;
    for (size_t k = 0; k < o->len; k++) {
        if (!(o->durations[k] > vanish))
            continue;
        const int8_t *slip = o->slips + k * (size_t)n1;
        for (int j = 0; j < n1; j++)
            count += slip[j] != prev[j];
        prev = slip;
    }
    return count;
}

/* -- linear algebra ------------------------------------------------------------------------- */

int cr_solve_identity_minus(int n, const double *A, const double *r, double *x, double *lu,
                            int *piv, double singular)
{
    for (int i = 0; i < n; i++) {
        for (int c = 0; c < n; c++)
            lu[i * n + c] = (i == c ? 1.0 : 0.0) - A[i * n + c];
        x[i] = r[i];
    }
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(lu[i * n + k]) > fabs(lu[p * n + k]))
                p = i;
        piv[k] = p;
        if (!(fabs(lu[p * n + k]) > singular))
            return 0;
        if (p != k) {
            for (int c = 0; c < n; c++) {
                double t = lu[k * n + c];
                lu[k * n + c] = lu[p * n + c];
                lu[p * n + c] = t;
            }
            double t = x[k];
            x[k] = x[p];
            x[p] = t;
        }
        for (int i = k + 1; i < n; i++) {
            double f = lu[i * n + k] / lu[k * n + k];
            if (f == 0.0)
                continue;
            for (int c = k; c < n; c++)
                lu[i * n + c] -= f * lu[k * n + c];
            x[i] -= f * x[k];
        }
    }
    for (int k = n - 1; k >= 0; k--) {
        double s = x[k];
        for (int c = k + 1; c < n; c++)
            s -= lu[k * n + c] * x[c];
        x[k] = s / lu[k * n + k];
    }
    return 1;
}

static double max_abs(int count, const double *a)
{
    double s = 0.0;
    for (int i = 0; i < count; i++)
        s = fmax(s, fabs(a[i]));
    return s;
}

/* out = a b (n x n); out must not alias a or b. */
static void product(int n, const double *a, const double *b, double *out)
{
    for (int i = 0; i < n; i++)
        for (int c = 0; c < n; c++) {
            double s = 0.0;
            for (int k = 0; k < n; k++)
                s += a[i * n + k] * b[k * n + c];
            out[i * n + c] = s;
        }
}

/* A nilpotent A (a period that erases its start after finitely many periods) computes as a
 * matrix of round-off whose eigenvalues are ~eps^(1/n), not 0. A is given in the energy
 * metric, where |A| <= 1: an A^n below n times this is zero, and so is its spectral radius
 * (the resolution is about (64 n eps)^(1/n): 2e-7 for N = 2). */
#define NILPOTENT (64.0 * DBL_EPSILON)

/* Gelfand's formula rho = lim ||A^k||^(1/k), k = 2^m by repeated squaring, normalised at each
 * squaring so that nothing under- or overflows; log ||A^(2^m)|| accumulates in `logr`. */
static double gelfand(int n, const double *A, double *work)
{
    int nn = n * n;
    double *b = work, *c = work + nn;
    double s = max_abs(nn, A);
    if (s == 0.0)
        return 0.0;
    for (int i = 0; i < nn; i++)
        b[i] = A[i] / s;
    double logr = log(s), rel = 0.0; /* rel: log ||(A / s)^(2^m)||, while 2^m < n */
    long long power = 1;
    for (int m = 1; m <= 60; m++) {
        product(n, b, b, c);
        double t = max_abs(nn, c);
        if (t == 0.0)
            return 0.0;
        logr += ldexp(log(t), -m);
        power *= 2;
        rel = 2.0 * rel + log(t);
        if (power >= n && power / 2 < n && (double)power * log(s) + rel <= log(NILPOTENT * n))
            return 0.0;
        for (int i = 0; i < nn; i++)
            b[i] = c[i] / t;
    }
    return exp(logr);
}

double cr_spectral_radius(int n, const double *A, double *work)
{
    if (n == 1)
        return fabs(A[0]) <= NILPOTENT ? 0.0 : fabs(A[0]);
    if (n != 2)
        return gelfand(n, A, work);
    double a = A[0], b = A[1], c = A[2], d = A[3];
    double scale = fmax(fmax(fabs(a), fabs(b)), fmax(fabs(c), fabs(d)));
    if (scale == 0.0)
        return 0.0;
    double sq = fmax(fmax(fabs(a * a + b * c), fabs(a * b + b * d)),
                     fmax(fabs(c * a + d * c), fabs(c * b + d * d)));
    if (sq <= NILPOTENT * 2.0)
        return 0.0;
    double half = 0.5 * (a + d), det = a * d - b * c, disc = half * half - det;
    if (disc < 0.0) /* a complex pair: |lambda|^2 = det */
        return sqrt(det);
    double root = sqrt(disc);
    return fmax(fabs(half + root), fabs(half - root));
}
