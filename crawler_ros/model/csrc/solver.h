/*
 * The exact solver of the crawler model, in plain C (no Python.h): the one implementation of
 * the algorithm in the package. Read it as docs/model.md in code, one source per concept:
 *
 *   polytope.c    the stasis domain K: `cr_mark_faces()`, `cr_snap()` (a leg reaches a face)
 *   projection.c  `cr_project()`: the elastic predictor projected onto the tangent cone of K,
 *                 solved as an LCP on the active faces for the leg velocities
 *   evolution.c   `cr_advance()`: the face-to-face walk under a constant rate (exact contact
 *                 times, ties, the position snap), energy and dissipation
 *   events.c      `cr_record_slip()` (events.h): slip changes as columns (time, leg, before,
 *                 after)
 *   schedule.c    `cr_play()`: steps from a source (columns and a program of nested repeats)
 *   periodic.c    `cr_run_periods()`: whole periods until the motion is periodic, the exact
 *                 limit cycle of the period map (orbit.c: its tangent and linear algebra)
 *   solver.c      the solver's memory, laid out from the tables below, and its model
 *
 * The CPython binding (`_kernel.c`) converts arguments and results, nothing else; the Python
 * package keeps the concepts that are not the algorithm (parameters, the stasis domain's
 * geometry, regimes, schedules). An independent Python implementation of the same algorithm,
 * test/oracle/, performs the same floating-point operations in the same order, and the tests
 * compare both with `==` (test/test_kernel.py).
 *
 * Errors are `cr_status` codes; the binding turns them into Python exceptions.
 */
#ifndef CRAWLER_SOLVER_H
#define CRAWLER_SOLVER_H

#include <stddef.h>
#include <stdint.h>

typedef enum {
    CR_OK = 0,
    CR_NO_MEMORY,         /* an allocation failed */
    CR_LCP_UNSOLVED,      /* the sliding LCP has no solution: excluded by the theory */
    CR_TOO_MANY_CONTACTS, /* more face contacts in one interval than the model allows */
    CR_STOPPED,           /* a hook returned non-zero: its caller knows why */
    CR_BAD_LENGTH,        /* a step's rate has another length than N (sources of the binding) */
    CR_BAD_DURATION,      /* a duration is negative or not finite */
    CR_BAD_STEP_INDEX,    /* program: a step index out of range */
    CR_MALFORMED_REPEAT,  /* program: a repeat's count or length does not fit */
    CR_TOO_DEEP,          /* program: repeats nested deeper than the program allows */
    CR_BAD_ARGUMENT       /* a value out of its documented range */
} cr_status;

/* Pivots allowed before the exhaustive search: 2^active + 2, capped at 2^30 + 2 (the oracle
 * uses the same rule). Murty's method ends far sooner on the P-matrices of a crawler. */
long cr_pivot_budget(int active);

typedef struct {
    int n;  /* segments */
    int n1; /* legs */
    double *a, *k, *len, *fp, *fm; /* a_i = k_i / L_i (from Python), friction bounds F+, F- */
    double *lower, *upper, *diag;  /* -F+, F-, diag of the chain Laplacian D A D^T */
    double snap_tol, tie, stiffest; /* stiffest: max(diag), the velocity tolerance's scale */
    long max_contacts_per_leg, max_contacts;
} cr_model;

/* One projection: the constant-rate motion for an active set and a rate. */
typedef struct {
    double *udot, *tdot, *w;
    int *active; /* faces still active afterwards */
    int unique;
    double dissipation;
} cr_motion;

typedef struct {
    double *q, *cp, *dp, *x, *udot, *w;
    int *sliding, *order, *on, *combo;
} cr_scratch;

typedef struct {
    double time, work, dissipated;
    long long event_count;
    int unique_now, unique;
    double *eps, *legs, *tension, *velocity, *eps_rate;
    int *active, *slip;
} cr_state;

typedef struct {
    double *time;
    int32_t *leg;
    int8_t *before, *after;
    size_t len, cap;
} cr_events;

/* Callbacks of a run; each returns 0 to go on, non-zero to stop it (status CR_STOPPED). */
typedef struct {
    int (*on_segment)(void *ctx, double t0);   /* after each stretch of constant motion */
    int (*poll)(void *ctx, long long played);  /* every few steps (played >= 0) or periods */
    void *ctx;
} cr_hooks;

struct cr_orbit; /* periodic.c: the tangent and the type of the period being played */

/* Projections already made in a run whose rates stay put (a periodic run: one rate per step
 * of the period): the projection depends only on the model, the active set and the rate, so
 * a period played again finds its own (projection.c; bit for bit what cr_project() gives). */
typedef struct {
    const double **rate; /* per slot: the key's rate (its address), NULL when empty */
    uint64_t *faces;     /* per slot: the key's active set, base 3 */
    cr_motion *motion;   /* per slot: the projection */
    int slots, used;     /* slots: a power of two */
} cr_cache;

/* Active sets of up to this many legs have a base-3 code in 64 bits (3^40 < 2^64). */
#define CR_CACHE_MAX_LEGS 40

typedef struct {
    cr_model model;
    cr_scratch scratch;
    cr_motion motion;
    cr_state state;
    cr_events events;
    int *walk_slip, *walk_hits, *walk_faces; /* per-stretch scratch of cr_advance() */
    double *rate, *spare;                    /* scratch of callers: a rate, N values */
    int *spare_faces;                        /* scratch of callers: N + 1 faces */
    int record;                              /* keep events as columns */
    cr_hooks hooks;
    struct cr_orbit *orbit; /* set while a period's tangent is propagated (periodic.c) */
    cr_cache *cache;        /* set while a periodic run plays (periodic.c), else NULL */
    struct cr_periodic *periodic; /* periodic.c's workspace, made on first use */
    void *block;
} cr_solver;

/*
 * Every array of a solver, declared once: X(type, member, count), the count in segments n or
 * legs n1. `cr_solver_new()` lays them out one after the other in one block, each offset
 * computed from the ones before (as MuJoCo declares mjData); nothing is counted by hand.
 */
#define CR_SOLVER_ARRAYS(X)                                                                   \
    X(double, model.a, n)                                                                     \
    X(double, model.k, n)                                                                     \
    X(double, model.len, n)                                                                   \
    X(double, model.fp, n1)                                                                   \
    X(double, model.fm, n1)                                                                   \
    X(double, model.lower, n1)                                                                \
    X(double, model.upper, n1)                                                                \
    X(double, model.diag, n1)                                                                 \
    X(double, scratch.q, n1)                                                                  \
    X(double, scratch.cp, n1)                                                                 \
    X(double, scratch.dp, n1)                                                                 \
    X(double, scratch.x, n1)                                                                  \
    X(double, scratch.udot, n1)                                                               \
    X(double, scratch.w, n1)                                                                  \
    X(int, scratch.sliding, n1)                                                               \
    X(int, scratch.order, n1)                                                                 \
    X(int, scratch.on, n1)                                                                    \
    X(int, scratch.combo, n1)                                                                 \
    X(double, motion.udot, n1)                                                                \
    X(double, motion.tdot, n)                                                                 \
    X(double, motion.w, n1)                                                                   \
    X(int, motion.active, n1)                                                                 \
    X(double, state.eps, n)                                                                   \
    X(double, state.legs, n1)                                                                 \
    X(double, state.tension, n)                                                               \
    X(double, state.velocity, n1)                                                             \
    X(double, state.eps_rate, n)                                                              \
    X(int, state.active, n1)                                                                  \
    X(int, state.slip, n1)                                                                    \
    X(int, walk_slip, n1)                                                                     \
    X(int, walk_hits, n1)                                                                     \
    X(int, walk_faces, n1)                                                                    \
    X(double, rate, n)                                                                        \
    X(double, spare, n)                                                                       \
    X(int, spare_faces, n1)

/* Bytes of `count` items of `type`, rounded up so that every array starts 16-aligned. */
#define CR_ARRAY_BYTES(type, count) ((sizeof(type) * (size_t)(count) + 15u) & ~(size_t)15u)

/* solver.c */
cr_status cr_solver_new(cr_solver *sv, int segments); /* zeroed state, record on */
void cr_solver_free(cr_solver *sv);
/* After a, k, len, fp, fm were written: the derived model (bounds, diagonal, limits). */
void cr_derive_model(cr_model *m, double snap_tol, double tie, long max_contacts_per_leg);
/* Time, energy, events, slips and rates cleared: the start of a run from the state set. */
void cr_fresh_start(cr_solver *sv);

/* polytope.c */
void cr_mark_faces(const cr_model *m, int *active, const double *tension, double tol);
void cr_snap(const cr_model *m, int *active, const double *tension);
int cr_outside(const cr_model *m, const double *tension, double tol);

/* projection.c: the motion on `active` under rate `epsdot`, into `out` */
cr_status cr_project(const cr_model *m, cr_scratch *s, const int *active, const double *epsdot,
                     cr_motion *out);

/* The projection for the state's active set under `rate`, from `cache` when it was made
 * before (else made into sv->motion and kept there). */
cr_status cr_project_cached(cr_solver *sv, cr_cache *cache, const double *rate,
                            const cr_motion **out);
void cr_cache_clear(cr_cache *cache);

/* evolution.c: hold `rate` for `duration`, exactly */
cr_status cr_advance(cr_solver *sv, const double *rate, double duration);

/* events.c (recording one: cr_record_slip() in events.h) */
cr_status cr_events_grow(cr_events *ev);
void cr_events_free(cr_events *ev);

/* schedule.c: where the next step comes from */
typedef struct cr_source {
    /* The next step into *duration and rate[n]: CR_OK with *have = 1, or *have = 0 at the
     * end; any other status stops the play. */
    cr_status (*next)(struct cr_source *src, int n, double *duration, double *rate, int *have);
} cr_source;

/* Steps as columns (durations[count], rates[count * n]) played in order, or by a program of
 * ops: i >= 0 plays step i; -1, count, length repeats the next `length` ops `count` times
 * (repeats nest). */
typedef struct {
    cr_source base;
    const double *durations, *rates;
    const int64_t *ops;
    size_t count, nops, pc;
    int64_t *frames; /* per open repeat: start, end, remaining */
    size_t depth, max_depth;
} cr_program;

cr_status cr_program_init(cr_program *p, const double *durations, const double *rates,
                          size_t count, const int64_t *ops, size_t nops);
void cr_program_free(cr_program *p);
cr_status cr_check_durations(const double *d, size_t count);
/* Play every step of `src`, at most `limit` (< 0: no limit); `hooks.poll(played)` every
 * `every` steps. *played counts the steps played. */
cr_status cr_play(cr_solver *sv, cr_source *src, long long limit, long long every,
                  long long *played);

/* periodic.c */
typedef struct {
    const double *durations, *rates; /* one period: durations[steps], rates[steps * n] */
    size_t steps;
    long long max_periods;
    double tol;  /* the iteration's periodicity test (relative) */
    int exact;   /* solve the limit cycle (else: only today's iteration) */
} cr_period;

typedef struct {
    long long periods_run;         /* every period played, verification included */
    long long periods_to_periodic; /* periods played before the orbit's piece was entered; -1 */
    long long events;              /* slip events per period of the orbit (or the last period) */
    double displacement, dissipated; /* per period, of the orbit (or the last period) */
    double stroke;                 /* the period's sum of |eps rate| x duration */
    double contraction;            /* spectral radius of the period map's A; NaN if unknown */
    int periodic;                  /* a periodic orbit was found (exactly or by iteration) */
    int orbit_exact;               /* found as the isolated fixed point, verified */
} cr_periodic_out;

/* The result of a point not (yet) run: nothing played, not periodic, contraction unknown. */
#define CR_PERIODIC_NONE ((cr_periodic_out){.periods_to_periodic = -1, .contraction = NAN})

cr_status cr_run_periods(cr_solver *sv, const cr_period *period, cr_periodic_out *out);
void cr_periodic_free(cr_solver *sv);

#endif
