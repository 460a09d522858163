/*
 * The projection of the elastic predictor onto the tangent cone of K, solved for the leg
 * velocities (docs/model.md, "What the solver computes"). With w = D Tdot the friction-force
 * rates and M = D A D^T the weighted chain Laplacian, for every leg j on a bound with sign s_j:
 *
 *     w = M udot + q,  q_j = k_j epsdot_j - k_{j-1} epsdot_{j-1},
 *     s_j udot_j >= 0,  s_j w_j >= 0,  udot_j w_j = 0,   udot_j = 0 off the bounds:
 *
 * an LCP whose matrix is positive definite as long as one leg is off its bound, solved by
 * Murty's least-index principal pivoting (Thomas solves on the chain Laplacian). With every
 * leg on a bound, udot is fixed only up to a common translation: the least-squares rule.
 */
#include <math.h>
#include <string.h>

#include "solver.h"

long cr_pivot_budget(int active) { return (1L << (active < 30 ? active : 30)) + 2; }

/* Solve M_PP udot_P = -q_P by the Thomas algorithm; P = legs with sliding[j], ascending. */
static void velocities(const cr_model *m, cr_scratch *s, const int *sliding, double *udot)
{
    int n1 = m->n1, count = 0, prev = -2;
    for (int j = 0; j < n1; j++) {
        udot[j] = 0.0;
        if (sliding[j])
            s->order[count++] = j;
    }
    if (count == 0)
        return;
    for (int i = 0; i < count; i++) {
        int j = s->order[i];
        double b = m->diag[j], r = -s->q[j];
        if (j == prev + 1) {
            double off = -m->a[prev];
            double piv = b - off * s->cp[i - 1];
            s->cp[i] = (j < m->n) ? (-m->a[j] / piv) : 0.0;
            s->dp[i] = (r - off * s->dp[i - 1]) / piv;
        } else {
            s->cp[i] = (j < m->n) ? (-m->a[j] / b) : 0.0;
            s->dp[i] = r / b;
        }
        prev = j;
    }
    s->x[count - 1] = s->dp[count - 1];
    for (int i = count - 2; i >= 0; i--) {
        int coupled = s->order[i + 1] == s->order[i] + 1;
        s->x[i] = s->dp[i] - (coupled ? s->cp[i] * s->x[i + 1] : 0.0);
    }
    for (int i = 0; i < count; i++)
        udot[s->order[i]] = s->x[i];
}

/* The friction-force rates w = M udot + q. */
static void rates_of(const cr_model *m, const double *q, const double *udot, double *w)
{
    for (int j = 0; j < m->n1; j++) {
        double r = m->diag[j] * udot[j] + q[j];
        if (j >= 1)
            r -= m->a[j - 1] * udot[j - 1];
        if (j < m->n)
            r -= m->a[j] * udot[j + 1];
        w[j] = r;
    }
}

typedef struct {
    const int *active; /* the faces the projection starts from */
    int non;           /* how many: s->on[0 .. non) */
    double vtol, ftol; /* round-off of a velocity, of a force rate */
} problem;

/* The first leg on a bound that breaks complementarity, or -1. */
static int violation(const problem *p, const cr_scratch *s)
{
    const int *active = p->active, *on = s->on, *sliding = s->sliding;
    const double *udot = s->udot, *w = s->w, vtol = p->vtol, ftol = p->ftol;
    for (int i = 0; i < p->non; i++) {
        int j = on[i];
        double sgn = (double)active[j];
        if ((sliding[j] && sgn * udot[j] < -vtol) || (!sliding[j] && sgn * w[j] < -ftol))
            return j;
    }
    return -1;
}

/* Velocities and rates for the legs s->sliding; 1 if they solve the LCP. */
static int solved(const cr_model *m, cr_scratch *s, const problem *p)
{
    velocities(m, s, s->sliding, s->udot);
    rates_of(m, s->q, s->udot, s->w);
    return violation(p, s) < 0;
}

/* q, the legs on a bound (s->on) and the tolerances, scaled by the predictor. */
static problem set_up(const cr_model *m, cr_scratch *s, const int *active, const double *epsdot)
{
    int n = m->n, n1 = m->n1;
    problem p = {active, 0, 0.0, 0.0};
    for (int j = 0; j < n1; j++) {
        double hi = (j < n) ? m->k[j] * epsdot[j] : 0.0;
        double lo = (j >= 1) ? m->k[j - 1] * epsdot[j - 1] : 0.0;
        s->q[j] = hi - lo;
    }
    double scale = 0.0;
    for (int i = 0; i < n; i++)
        scale += fabs(m->k[i] * epsdot[i]);
    p.ftol = 1e-12 * scale;
    /* a velocity error v changes a force rate by at most max(diag) * v: keep that <= ftol */
    p.vtol = p.ftol / m->stiffest;
    for (int j = 0; j < n1; j++) {
        s->sliding[j] = 0;
        if (active[j])
            s->on[p.non++] = j;
    }
    return p;
}

/* Murty's least-index principal pivoting: finite for P-matrices. */
static int pivot(const cr_model *m, cr_scratch *s, const problem *p)
{
    long budget = cr_pivot_budget(p->non);
    for (long it = 0; it < budget; it++) {
        velocities(m, s, s->sliding, s->udot);
        rates_of(m, s->q, s->udot, s->w);
        int bad = violation(p, s);
        if (bad < 0)
            return 1;
        s->sliding[bad] ^= 1;
    }
    return 0;
}

/* Every leg on a bound (or pivoting stalled): proper subsets of `on` as the sliding legs,
 * smallest first, each size in lexicographic order. */
static int exhaustive(const cr_model *m, cr_scratch *s, const problem *p)
{
    int n1 = m->n1, non = p->non;
    for (int size = 0; size < n1 && size <= non; size++) {
        for (int i = 0; i < size; i++)
            s->combo[i] = i;
        for (;;) {
            for (int j = 0; j < n1; j++)
                s->sliding[j] = 0;
            for (int i = 0; i < size; i++)
                s->sliding[s->on[s->combo[i]]] = 1;
            if (solved(m, s, p))
                return 1;
            int i = size - 1;
            while (i >= 0 && s->combo[i] == i + non - size)
                i--;
            if (i < 0)
                break;
            s->combo[i]++;
            for (int r = i + 1; r < size; r++)
                s->combo[r] = s->combo[r - 1] + 1;
        }
    }
    return 0;
}

/* All legs on a bound: udot + c is admissible for c in [lo, hi]; the least-squares c. Returns
 * 0 (motion not unique) when the interval is wider than round-off, 1 otherwise. */
static int least_squares_translation(const cr_model *m, const problem *p, double *udot,
                                     const double *w)
{
    int n1 = m->n1;
    double lo = -INFINITY, hi = INFINITY;
    for (int j = 0; j < n1; j++) {
        int b = p->active[j];
        if ((double)b * w[j] > p->ftol) { /* leaving its bound: must not slide */
            if (-udot[j] > lo)
                lo = -udot[j];
            if (-udot[j] < hi)
                hi = -udot[j];
        } else if (b == 1) {
            if (-udot[j] > lo)
                lo = -udot[j];
        } else if (-udot[j] < hi) {
            hi = -udot[j];
        }
    }
    if (hi - lo <= p->vtol)
        return 1;
    double total = 0.0;
    for (int j = 0; j < n1; j++)
        total += udot[j];
    double c = -total / n1;
    if (lo > c)
        c = lo;
    if (hi < c)
        c = hi;
    for (int j = 0; j < n1; j++)
        udot[j] = udot[j] + c;
    return 0;
}

/* Round-off velocities to zero, faces left, tension rates and dissipation. */
static void finish(const cr_model *m, const problem *p, const double *epsdot, cr_motion *out)
{
    int n = m->n, n1 = m->n1;
    double *udot = out->udot, *w = out->w;
    for (int j = 0; j < n1; j++) {
        if (fabs(udot[j]) <= p->vtol)
            udot[j] = 0.0;
        int b = p->active[j];
        out->active[j] = (b && udot[j] == 0.0 && (double)b * w[j] > p->ftol) ? 0 : b;
    }
    for (int i = 0; i < n; i++)
        out->tdot[i] = m->a[i] * (udot[i + 1] - udot[i]) - m->k[i] * epsdot[i];
    double dissipation = 0.0;
    for (int j = 0; j < n1; j++)
        dissipation += (udot[j] > 0.0) ? m->fp[j] * udot[j] : -m->fm[j] * udot[j];
    out->dissipation = dissipation;
}

cr_status cr_project(const cr_model *m, cr_scratch *s, const int *active, const double *epsdot,
                     cr_motion *out)
{
    int n1 = m->n1;
    problem p = set_up(m, s, active, epsdot);
    int everything = p.non == n1, found = 0;
    if (p.non == 0) { /* inside K: stasis, the tension follows the elastic predictor */
        for (int j = 0; j < n1; j++) {
            s->udot[j] = 0.0;
            s->w[j] = s->q[j];
        }
        found = 1;
    } else if (!everything) {
        found = pivot(m, s, &p);
    }
    if (!found && !exhaustive(m, s, &p))
        return CR_LCP_UNSOLVED; /* excluded by the theory, kept as a guard */
    memcpy(out->udot, s->udot, sizeof(double) * (size_t)n1);
    memcpy(out->w, s->w, sizeof(double) * (size_t)n1);
    out->unique = everything ? least_squares_translation(m, &p, out->udot, out->w) : 1;
    finish(m, &p, epsdot, out);
    return CR_OK;
}

/* -- the cache of a periodic run ------------------------------------------------------------ */

void cr_cache_clear(cr_cache *cache)
{
    for (int i = 0; i < cache->slots; i++)
        cache->rate[i] = NULL;
    cache->used = 0;
}

cr_status cr_project_cached(cr_solver *sv, cr_cache *cache, const double *rate,
                            const cr_motion **out)
{
    const cr_model *m = &sv->model;
    uint64_t faces = 0;
    for (int j = m->n1 - 1; j >= 0; j--)
        faces = 3 * faces + (uint64_t)(sv->state.active[j] + 1);
    uint64_t h = ((uint64_t)(uintptr_t)rate >> 3) * 0x9E3779B97F4A7C15ull ^ faces;
    unsigned mask = (unsigned)cache->slots - 1u; /* slots: a power of two */
    unsigned slot = (unsigned)(h ^ (h >> 29)) & mask;
    for (int probe = 0; probe < cache->slots; probe++) {
        if (cache->rate[slot] == NULL)
            break;
        if (cache->rate[slot] == rate && cache->faces[slot] == faces) {
            *out = &cache->motion[slot];
            return CR_OK;
        }
        slot = (slot + 1u) & mask;
    }
    int keep = cache->rate[slot] == NULL && 4 * (cache->used + 1) <= 3 * cache->slots;
    cr_motion *into = keep ? &cache->motion[slot] : &sv->motion;
    cr_status rc = cr_project(m, &sv->scratch, sv->state.active, rate, into);
    *out = into;
    if (rc == CR_OK && keep) {
        cache->rate[slot] = rate;
        cache->faces[slot] = faces;
        cache->used++;
    }
    return rc;
}
