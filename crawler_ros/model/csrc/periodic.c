/*
 * Whole periods of a gait until the motion is periodic, and its exact limit cycle
 * (docs/model.md, "Exact limit cycles").
 *
 * Over one period the tension T (N numbers: with eps back where it started, the shape up to
 * a translation is T / a + L (1 + eps)) goes through the map z -> A z + b, affine on each
 * piece where the period's combinatorial type (the sequence of active sets) is the same.
 * Periods are played until two in a row have the same type; A is the tangent propagated
 * through that period (orbit.c), the fixed point z* = z_p + (I - A)^{-1} A (z_p - z_{p-1}) is
 * verified by playing one period from it (back to z* to a few ulps, else Newton steps with
 * that period's own A), and the orbit's displacement, dissipation and events are those of
 * the period played from z*. Where 1 is an eigenvalue of A (a family of periodic orbits), no
 * type repeats, or the verification fails, the iteration goes on as it always did: until the
 * state after a period equals the one before to `tol`.
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "orbit.h"
#include "solver.h"

/* The orbit comes back to itself to this, relative to the largest friction bound. */
#define CR_VERIFY (64.0 * DBL_EPSILON)
/* A stretch of the orbit shorter than this times the period is round-off, not motion. */
#define CR_VANISH (64.0 * DBL_EPSILON)
/* I - A with a pivot below this (A is scaled to the energy metric, where |A| <= 1): 1 is
 * an eigenvalue of A, the orbit is not isolated. */
#define CR_SINGULAR 1e-12
/* z* must lie in K to this, relative to the largest friction bound (polytope.DOMAIN_TOL). */
#define CR_INSIDE 1e-12
/* Newton steps after the first play from z*. */
#define CR_NEWTON 3

/* One saved state: where a period starts, or the iteration to come back to. */
typedef struct {
    double *eps, *legs, *tension, *velocity, *eps_rate;
    int *active, *slip;
    double time, work, dissipated;
    long long event_count;
    size_t event_len;
    int unique_now, unique;
} saved;

struct cr_periodic {
    saved mark, back, start; /* the period's start; the iteration while verifying; z* */
    double force, body;      /* the point's largest friction bound and body length */
    double *A, *lu, *work, *root, *rhs, *step, *scale, *scaled; /* scale: sqrt(a_i) */
    int *piv;
    struct cr_orbit orbit;
    int orbit_ok;       /* the n x n arrays were allocated */
    cr_cache cache;     /* the run's projections (none for more than CR_CACHE_MAX_LEGS legs) */
    void *block, *dense, *cached;
};

#define CR_PERIODIC_ARRAYS(X)                                                                 \
    X(double, mark.eps, n)                                                                    \
    X(double, mark.legs, n1)                                                                  \
    X(double, mark.tension, n)                                                                \
    X(double, mark.velocity, n1)                                                              \
    X(double, mark.eps_rate, n)                                                               \
    X(int, mark.active, n1)                                                                   \
    X(int, mark.slip, n1)                                                                     \
    X(double, back.eps, n)                                                                    \
    X(double, back.legs, n1)                                                                  \
    X(double, back.tension, n)                                                                \
    X(double, back.velocity, n1)                                                              \
    X(double, back.eps_rate, n)                                                               \
    X(int, back.active, n1)                                                                   \
    X(int, back.slip, n1)                                                                     \
    X(double, start.eps, n)                                                                   \
    X(double, start.legs, n1)                                                                 \
    X(double, start.tension, n)                                                               \
    X(double, start.velocity, n1)                                                             \
    X(double, start.eps_rate, n)                                                              \
    X(int, start.active, n1)                                                                  \
    X(int, start.slip, n1)                                                                    \
    X(double, root, n)                                                                        \
    X(double, rhs, n)                                                                         \
    X(double, step, n)                                                                        \
    X(double, scale, n)                                                                       \
    X(double, scaled, n)                                                                      \
    X(int, piv, n)                                                                            \
    X(double, orbit.u, n)                                                                     \
    X(double, orbit.v_minus, n)                                                               \
    X(double, orbit.after.udot, n1)                                                           \
    X(double, orbit.after.tdot, n)                                                            \
    X(double, orbit.after.w, n1)                                                              \
    X(int, orbit.after.active, n1)

/* The dense n x n arrays, only for N <= CR_ORBIT_MAX_SEGMENTS. */
#define CR_ORBIT_ARRAYS(X)                                                                    \
    X(double, orbit.J, n * n)                                                                 \
    X(double, A, n * n)                                                                       \
    X(double, lu, n * n)                                                                      \
    X(double, work, 2 * n * n)

#define CR_SIZE(type, member, count) bytes += CR_ARRAY_BYTES(type, count);
#define CR_PLACE(type, member, count)                                                         \
    ws->member = (type *)(void *)(block + offset);                                            \
    offset += CR_ARRAY_BYTES(type, count);

static char *layout_block(size_t bytes)
{
    return calloc(1, bytes ? bytes : 1);
}

/* Slots of the projection cache: a period of a few steps meets a few active sets each. */
#define CR_CACHE_SLOTS 128

/* The cache's arrays in one block: keys, then each slot's motion. */
static void *cache_new(cr_cache *c, int n, int n1)
{
    size_t per = CR_ARRAY_BYTES(double, n1) * 2 + CR_ARRAY_BYTES(double, n) +
                 CR_ARRAY_BYTES(int, n1);
    size_t head = CR_ARRAY_BYTES(const double *, CR_CACHE_SLOTS) +
                  CR_ARRAY_BYTES(uint64_t, CR_CACHE_SLOTS) +
                  CR_ARRAY_BYTES(cr_motion, CR_CACHE_SLOTS);
    char *block = calloc(1, head + per * CR_CACHE_SLOTS);
    if (block == NULL)
        return NULL;
    c->rate = (const double **)(void *)block;
    c->faces = (uint64_t *)(void *)(block + CR_ARRAY_BYTES(const double *, CR_CACHE_SLOTS));
    c->motion = (cr_motion *)(void *)(block + CR_ARRAY_BYTES(const double *, CR_CACHE_SLOTS) +
                                      CR_ARRAY_BYTES(uint64_t, CR_CACHE_SLOTS));
    for (int i = 0; i < CR_CACHE_SLOTS; i++) {
        char *at = block + head + per * (size_t)i;
        cr_motion *mo = &c->motion[i];
        mo->udot = (double *)(void *)at;
        mo->w = (double *)(void *)(at + CR_ARRAY_BYTES(double, n1));
        mo->tdot = (double *)(void *)(at + 2 * CR_ARRAY_BYTES(double, n1));
        mo->active = (int *)(void *)(at + 2 * CR_ARRAY_BYTES(double, n1) +
                                     CR_ARRAY_BYTES(double, n));
    }
    c->slots = CR_CACHE_SLOTS;
    return block;
}

static struct cr_periodic *workspace(cr_solver *sv)
{
    if (sv->periodic != NULL)
        return sv->periodic;
    int n = sv->model.n, n1 = sv->model.n1;
    struct cr_periodic *ws = calloc(1, sizeof(*ws));
    if (ws == NULL)
        return NULL;
    size_t bytes = 0, offset = 0;
    CR_PERIODIC_ARRAYS(CR_SIZE)
    char *block = layout_block(bytes);
    if (block == NULL) {
        free(ws);
        return NULL;
    }
    CR_PERIODIC_ARRAYS(CR_PLACE)
    ws->block = block;
    ws->orbit.n = n;
    if (n <= CR_ORBIT_MAX_SEGMENTS) {
        bytes = offset = 0;
        CR_ORBIT_ARRAYS(CR_SIZE)
        block = layout_block(bytes);
        if (block != NULL) {
            CR_ORBIT_ARRAYS(CR_PLACE)
            ws->dense = block;
            ws->orbit_ok = 1;
        }
    }
    if (n1 <= CR_CACHE_MAX_LEGS)
        ws->cached = cache_new(&ws->cache, n, n1); /* NULL: none, the runs go uncached */
    sv->periodic = ws;
    return ws;
}

#undef CR_SIZE
#undef CR_PLACE

void cr_periodic_free(cr_solver *sv)
{
    struct cr_periodic *ws = sv->periodic;
    if (ws == NULL)
        return;
    free(ws->orbit.durations);
    free(ws->orbit.slips);
    free(ws->dense);
    free(ws->cached);
    free(ws->block);
    free(ws);
    sv->periodic = NULL;
}

static void save(const cr_solver *sv, saved *s)
{
    const cr_state *st = &sv->state;
    size_t dn = sizeof(double) * (size_t)sv->model.n, dn1 = sizeof(double) * (size_t)sv->model.n1;
    size_t in1 = sizeof(int) * (size_t)sv->model.n1;
    memcpy(s->eps, st->eps, dn);
    memcpy(s->legs, st->legs, dn1);
    memcpy(s->tension, st->tension, dn);
    memcpy(s->velocity, st->velocity, dn1);
    memcpy(s->eps_rate, st->eps_rate, dn);
    memcpy(s->active, st->active, in1);
    memcpy(s->slip, st->slip, in1);
    s->time = st->time;
    s->work = st->work;
    s->dissipated = st->dissipated;
    s->event_count = st->event_count;
    s->event_len = sv->events.len;
    s->unique_now = st->unique_now;
    s->unique = st->unique;
}

static void restore(cr_solver *sv, const saved *s)
{
    cr_state *st = &sv->state;
    size_t dn = sizeof(double) * (size_t)sv->model.n, dn1 = sizeof(double) * (size_t)sv->model.n1;
    size_t in1 = sizeof(int) * (size_t)sv->model.n1;
    memcpy(st->eps, s->eps, dn);
    memcpy(st->legs, s->legs, dn1);
    memcpy(st->tension, s->tension, dn);
    memcpy(st->velocity, s->velocity, dn1);
    memcpy(st->eps_rate, s->eps_rate, dn);
    memcpy(st->active, s->active, in1);
    memcpy(st->slip, s->slip, in1);
    st->time = s->time;
    st->work = s->work;
    st->dissipated = s->dissipated;
    st->event_count = s->event_count;
    sv->events.len = s->event_len;
    st->unique_now = s->unique_now;
    st->unique = s->unique;
}

#define MAX2(a, b) ((a) > (b) ? (a) : (b)) /* finite values: fmax without the call */

/* The period start of the iteration: what its tests and measures read. */
static void mark_start(const cr_solver *sv, saved *s)
{
    const cr_state *st = &sv->state;
    size_t dn = sizeof(double) * (size_t)sv->model.n, dn1 = sizeof(double) * (size_t)sv->model.n1;
    memcpy(s->eps, st->eps, dn);
    memcpy(s->legs, st->legs, dn1);
    memcpy(s->tension, st->tension, dn);
    memcpy(s->slip, st->slip, sizeof(int) * (size_t)sv->model.n1);
    s->dissipated = st->dissipated;
    s->event_count = st->event_count;
}

static int close_to(double a, double b, double tol)
{
    return fabs(a - b) <= tol * MAX2(1.0, MAX2(fabs(a), fabs(b)));
}

/* The point's scales: the largest friction bound, the body length, sqrt(a_i). */
static void scales(const cr_solver *sv, struct cr_periodic *ws)
{
    const cr_model *m = &sv->model;
    ws->force = ws->body = 0.0;
    for (int j = 0; j < m->n1; j++)
        ws->force = MAX2(ws->force, MAX2(m->fp[j], m->fm[j]));
    for (int i = 0; i < m->n; i++) {
        ws->body += m->len[i];
        ws->scale[i] = sqrt(m->a[i]);
    }
}

/* Is the state the marked one up to a common translation of the legs (relative `tol`)? Shapes
 * z_i = u_{i+1} - u_i are compared relative to the body length, tensions to the largest
 * friction bound, eps to 1. */
static int repeats_mark(const cr_solver *sv, const struct cr_periodic *ws, double tol)
{
    const cr_model *m = &sv->model;
    const cr_state *st = &sv->state;
    const saved *mark = &ws->mark;
    double body = ws->body, force = ws->force;
    for (int i = 0; i < m->n; i++) {
        double z = st->legs[i + 1] - st->legs[i];
        double z0 = mark->legs[i + 1] - mark->legs[i];
        if (!close_to(z / body, z0 / body, tol) || !close_to(st->eps[i], mark->eps[i], tol) ||
            !close_to(st->tension[i] / force, mark->tension[i] / force, tol))
            return 0;
    }
    return 1;
}

static int eps_returns(const cr_solver *sv, const saved *mark, double tol)
{
    for (int i = 0; i < sv->model.n; i++)
        if (!close_to(sv->state.eps[i], mark->eps[i], tol))
            return 0;
    return 1;
}

/* max_i |T_i - T0_i|, relative to the largest friction bound. */
static double tension_gap(const cr_solver *sv, const struct cr_periodic *ws, const double *t0)
{
    double gap = 0.0;
    for (int i = 0; i < sv->model.n; i++)
        gap = MAX2(gap, fabs(sv->state.tension[i] - t0[i]));
    return gap / ws->force;
}

static void identity(int n, double *a)
{
    memset(a, 0, sizeof(double) * (size_t)n * (size_t)n);
    for (int i = 0; i < n; i++)
        a[i * n + i] = 1.0;
}

/* Play one period from the state. With `orbit`, its type, stretches and contacts into the
 * workspace, and with `tangent` its A too. */
static cr_status play_period(cr_solver *sv, struct cr_periodic *ws, const cr_period *period,
                             int orbit, int tangent)
{
    cr_status rc = CR_OK;
    int n = sv->model.n;
    if (orbit) {
        cr_orbit_begin(&ws->orbit, tangent);
        sv->orbit = &ws->orbit;
    }
    for (size_t i = 0; i < period->steps && rc == CR_OK; i++)
        rc = cr_advance(sv, period->rates + i * (size_t)n, period->durations[i]);
    sv->orbit = NULL;
    if (rc == CR_OK && orbit && tangent)
        memcpy(ws->A, ws->orbit.J, sizeof(double) * (size_t)n * (size_t)n);
    else if (rc == CR_OK && orbit && ws->orbit.contacts == 0) /* no face met: A = I */
        identity(n, ws->A);
    if (rc == CR_OK && sv->hooks.poll != NULL && sv->hooks.poll(sv->hooks.ctx, -1))
        rc = CR_STOPPED;
    return rc;
}

/* A in the energy metric (coordinates T_i / sqrt(a_i)), where the period map is
 * non-expansive: its entries are bounded by 1 whatever the stiffnesses. */
static void metric(const cr_solver *sv, struct cr_periodic *ws, double *out)
{
    int n = sv->model.n;
    for (int i = 0; i < n; i++)
        for (int c = 0; c < n; c++)
            out[i * n + c] = ws->A[i * n + c] * ws->scale[c] / ws->scale[i];
}

/* x = (I - A)^{-1} r in tension units (r, x: n); 0 if 1 is an eigenvalue of A. */
static int solve(const cr_solver *sv, struct cr_periodic *ws, const double *r, double *x)
{
    int n = sv->model.n;
    double *scaled = ws->work;
    metric(sv, ws, scaled);
    for (int i = 0; i < n; i++)
        ws->scaled[i] = r[i] / ws->scale[i];
    if (!cr_solve_identity_minus(n, scaled, ws->scaled, x, ws->lu, ws->piv, CR_SINGULAR))
        return 0;
    for (int i = 0; i < n; i++)
        x[i] *= ws->scale[i];
    return 1;
}

static double contraction(const cr_solver *sv, struct cr_periodic *ws)
{
    int n = sv->model.n;
    metric(sv, ws, ws->lu);
    return cr_spectral_radius(n, ws->lu, ws->work);
}

/* Put the state at tension `root` (eps as it is), the legs' shape following it and the faces
 * it lies on (as cr_snap() finds them: the piece's own faces at its start are those of the
 * iterates, which z* need not share), the slips of the piece's start (`mark`). */
static void place(cr_solver *sv, const saved *mark, const double *root)
{
    const cr_model *m = &sv->model;
    cr_state *st = &sv->state;
    for (int i = 0; i < m->n; i++) {
        st->tension[i] = root[i];
        /* T = a ((u_{i+1} - u_i) - L - L eps): CrawlerParams.tension solved for the shape */
        st->legs[i + 1] = st->legs[i] + (root[i] / m->a[i] + m->len[i] + m->len[i] * st->eps[i]);
    }
    memset(st->active, 0, sizeof(int) * (size_t)m->n1);
    cr_snap(m, st->active, root);
    memcpy(st->slip, mark->slip, sizeof(int) * (size_t)m->n1);
}

/* The period's displacement (mean over legs of each leg's), dissipation and events since
 * `from` (the iteration's measure, bit for bit as it always was). */
static void measure(const cr_solver *sv, const saved *from, cr_periodic_out *out)
{
    double displacement = 0.0;
    for (int j = 0; j < sv->model.n1; j++)
        displacement += sv->state.legs[j] - from->legs[j];
    out->displacement = displacement / sv->model.n1;
    out->dissipated = sv->state.dissipated - from->dissipated;
    out->events = sv->state.event_count - from->event_count;
}

/* The period's stroke: the total variation of eps, summed over segments, in step order
 * then segment order (the sum the package has always made). */
static double stroke(const cr_period *period, int n)
{
    double total = 0.0;
    for (size_t s = 0; s < period->steps; s++)
        for (int i = 0; i < n; i++)
            total += fabs(period->rates[s * (size_t)n + (size_t)i]) * period->durations[s];
    return total;
}

/* The orbit's own events: its stretches of more than round-off length (orbit.c). */
static long long orbit_events(const cr_solver *sv, const struct cr_periodic *ws,
                              const cr_period *period)
{
    double duration = 0.0;
    for (size_t i = 0; i < period->steps; i++)
        duration += period->durations[i];
    return cr_orbit_events(&ws->orbit, sv->model.n1, CR_VANISH * duration);
}

/* Play from z* = ws->root (the faces and eps of the iteration's period start), with Newton
 * steps on each play's own A; *ok with the orbit measured in `out`. The state is left at the
 * end of the last play. */
static cr_status verify(cr_solver *sv, struct cr_periodic *ws, const cr_period *period,
                        cr_periodic_out *out, int *ok)
{
    int n = sv->model.n;
    cr_status rc;
    *ok = 0;
    for (int attempt = 0; attempt <= CR_NEWTON; attempt++) {
        if (cr_outside(&sv->model, ws->root, CR_INSIDE * ws->force) >= 0)
            return CR_OK; /* not a state of the crawler: the piece's fixed point is not z* */
        restore(sv, &ws->back);
        place(sv, &ws->mark, ws->root);
        save(sv, &ws->start);
        if ((rc = play_period(sv, ws, period, 1, 1)) != CR_OK)
            return rc;
        out->periods_run++;
        if (tension_gap(sv, ws, ws->root) <= CR_VERIFY &&
            eps_returns(sv, &ws->start, period->tol)) {
            measure(sv, &ws->start, out);
            out->events = orbit_events(sv, ws, period);
            *ok = 1;
            return CR_OK;
        }
        for (int i = 0; i < n; i++) /* Newton: z* += (I - A)^{-1} (P(z*) - z*) */
            ws->step[i] = sv->state.tension[i] - ws->root[i];
        if (!solve(sv, ws, ws->step, ws->rhs))
            return CR_OK;
        for (int i = 0; i < n; i++)
            ws->root[i] += ws->rhs[i];
    }
    return CR_OK;
}

typedef struct {
    long long run_start; /* the first period of the current run of one combinatorial type */
    uint64_t type;
    int tried, family; /* a candidate of this run failed; 1 is an eigenvalue of A */
} progress;

/* After a period of the iteration (period p, its A in ws->A): the orbit if this period came
 * back to its start, else the fixed point of its piece, verified. *done when `out` holds the
 * orbit; otherwise the iteration's state is as the period left it. */
static cr_status try_orbit(cr_solver *sv, struct cr_periodic *ws, const cr_period *period,
                           long long p, progress *pr, cr_periodic_out *out, int *done)
{
    int n = sv->model.n;
    *done = 0;
    double rho = 0.0;
    if (tension_gap(sv, ws, ws->mark.tension) <= CR_VERIFY) { /* z_{p-1} is the orbit */
        rho = contraction(sv, ws);
        for (int i = 0; i < n; i++)
            ws->step[i] = 0.0;
        out->orbit_exact = solve(sv, ws, ws->step, ws->rhs); /* isolated? */
        out->events = orbit_events(sv, ws, period);
        *done = 1;
    } else if (!pr->tried && !pr->family && p > pr->run_start) {
        for (int i = 0; i < n; i++) { /* (I - A) e = A (z_p - z_{p-1}), z* = z_p + e */
            double s = 0.0;
            for (int c = 0; c < n; c++)
                s += ws->A[i * n + c] * (sv->state.tension[c] - ws->mark.tension[c]);
            ws->step[i] = s;
        }
        if (!solve(sv, ws, ws->step, ws->root)) {
            pr->family = 1;
            return CR_OK;
        }
        for (int i = 0; i < n; i++)
            ws->root[i] += sv->state.tension[i];
        rho = contraction(sv, ws); /* of this piece, before verify() plays others */
        save(sv, &ws->back);
        cr_periodic_out trial = *out;
        cr_status rc = verify(sv, ws, period, &trial, done);
        if (rc != CR_OK)
            return rc;
        out->periods_run = trial.periods_run;
        if (!*done) {
            restore(sv, &ws->back);
            pr->tried = 1;
            return CR_OK;
        }
        *out = trial;
        out->orbit_exact = 1;
    }
    if (*done) {
        out->contraction = rho;
        out->periodic = 1;
        out->periods_to_periodic = pr->run_start - 1;
    }
    return CR_OK;
}

static cr_status run(cr_solver *sv, struct cr_periodic *ws, const cr_period *period,
                     cr_periodic_out *out)
{
    int exact = period->exact && ws->orbit_ok, done = 0;
    *out = CR_PERIODIC_NONE;
    out->stroke = stroke(period, sv->model.n);
    progress pr = {1, 0, 0, 0};
    scales(sv, ws);
    for (long long p = 1; p <= period->max_periods; p++) {
        mark_start(sv, &ws->mark);
        /* the first period's A is never a candidate's (no type repeats yet): its type only */
        cr_status rc = play_period(sv, ws, period, exact, p > 1);
        if (rc != CR_OK)
            return rc;
        if (exact && p == 1 && ws->orbit.contacts > 0 &&
            tension_gap(sv, ws, ws->mark.tension) <= CR_VERIFY) {
            /* it came back at once: its A is that of the period it plays again, with it */
            mark_start(sv, &ws->mark);
            out->periods_run++;
            if ((rc = play_period(sv, ws, period, 1, 1)) != CR_OK)
                return rc;
        }
        out->periods_run++;
        measure(sv, &ws->mark, out);
        if (exact) {
            if (p == 1 || ws->orbit.type != pr.type) { /* another piece: its own A */
                pr.run_start = p;
                pr.tried = pr.family = 0;
            }
            pr.type = ws->orbit.type;
            if (eps_returns(sv, &ws->mark, period->tol) &&
                (rc = try_orbit(sv, ws, period, p, &pr, out, &done)) != CR_OK)
                return rc;
            if (done)
                return CR_OK;
        }
        if (repeats_mark(sv, ws, period->tol)) { /* the iteration's test */
            out->periodic = 1;
            out->periods_to_periodic = exact ? pr.run_start - 1 : p;
            if (exact)
                out->contraction = contraction(sv, ws);
            return CR_OK;
        }
    }
    return CR_OK;
}

cr_status cr_run_periods(cr_solver *sv, const cr_period *period, cr_periodic_out *out)
{
    struct cr_periodic *ws = workspace(sv);
    if (ws == NULL)
        return CR_NO_MEMORY;
    if (ws->cached != NULL) { /* the period's rates stay where they are for the whole run */
        cr_cache_clear(&ws->cache);
        sv->cache = &ws->cache;
    }
    cr_status rc = run(sv, ws, period, out);
    sv->cache = NULL;
    return rc;
}
