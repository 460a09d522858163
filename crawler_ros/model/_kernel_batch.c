/*
 * The binding of the periodic batch: M crawlers of one N, each run until periodic, keyword
 * arguments in, named arrays out. Python (periodic.py) computes every point's springs,
 * initial state and tolerances; this file only moves columns in and out of the solver.
 * Every input is given per point ([M, ...]) or once for every point ([1, ...]: a row read
 * again for each point, so what a grid keeps fixed is neither copied M times nor computed
 * M times).
 */
#include "_kernel.h"

#include <math.h>
#include <string.h>

/* The inputs, by keyword; shapes in points M, segments N, legs N + 1, steps P. */
enum { B_SPRING, B_STIFFNESS, B_LENGTH, B_FP, B_FM, B_SNAP, B_DOMAIN, B_EPS, B_LEGS,
       B_TENSION, B_DURATIONS, B_RATES, B_ARRAYS };
static const char *batch_names[B_ARRAYS] = {
    "spring", "stiffness", "rest_length", "friction_forward", "friction_backward", "snap_tol",
    "domain_tol", "eps0", "legs0", "tension0", "durations", "rates"};

/* The outputs (the names of periodic.COLUMNS, and `outside`: 1 + the first leg whose
 * friction bound the initial tension breaks, that point not run, else 0): 'd' float64,
 * 'q' int64, '?' bool. */
enum { O_DISPLACEMENT, O_PERIODIC, O_TO_PERIODIC, O_EVENTS, O_DISSIPATED, O_STROKE,
       O_CONTRACTION, O_EXACT, O_UNIQUE, O_RUN, O_OUTSIDE, O_ARRAYS };
static const struct {
    const char *name;
    char format;
} batch_out[O_ARRAYS] = {{"displacement_per_period", 'd'}, {"periodic", '?'},
                         {"periods_to_periodic", 'q'},     {"events_per_period", 'q'},
                         {"dissipated_per_period", 'd'},   {"stroke_per_period", 'd'},
                         {"contraction", 'd'},
                         {"orbit_exact", '?'},             {"unique", '?'},
                         {"periods_run", 'q'},             {"outside", 'q'}};

typedef struct {
    Py_buffer in[B_ARRAYS];
    const double *v[B_ARRAYS];
    size_t stride[B_ARRAYS]; /* values from one point's row to the next: 0 for [1, ...] */
    PyObject *bytes[O_ARRAYS];
    char *col[O_ARRAYS];
    Py_ssize_t m, n, steps;
} batch;

/* The row widths of the inputs before the period's: N, N + 1 or one value. */
enum { W_N, W_N1, W_ONE };
static const int batch_width[B_DURATIONS] = {W_N,   W_N,   W_N, W_N1, W_N1,
                                             W_ONE, W_ONE, W_N, W_N1, W_N};

typedef struct {
    long long max_periods;
    double tol, tie;
    long per_leg;
    int exact;
} settings;

static void release(batch *b)
{
    for (int i = 0; i < B_ARRAYS; i++)
        if (b->in[i].obj != NULL)
            PyBuffer_Release(&b->in[i]);
    for (int i = 0; i < O_ARRAYS; i++)
        Py_CLEAR(b->bytes[i]);
}

/* Rows of input `i` (its first dimension) fit the batch's M: M, or 1 for every point; its
 * stride follows. */
static int rows_fit(batch *b, int i, Py_ssize_t width)
{
    Py_ssize_t rows = b->in[i].shape[0];
    if (rows != 1 && rows != b->m) {
        PyErr_Format(PyExc_ValueError, "%s: %zd rows, expected %zd (one per point) or 1 (the "
                     "same for every point)", batch_names[i], rows, b->m);
        return -1;
    }
    b->stride[i] = rows == 1 ? 0 : (size_t)width;
    return 0;
}

/* durations [P] or [M | 1, P]; rates [P, N] or [M | 1, P, N]: their shapes. */
static int period_shapes(batch *b)
{
    Py_buffer *d = &b->in[B_DURATIONS], *r = &b->in[B_RATES];
    b->steps = d->ndim >= 1 ? d->shape[d->ndim - 1] : 0;
    if ((d->ndim != 1 && d->ndim != 2) || b->steps < 1 || (r->ndim != 2 && r->ndim != 3) ||
        r->shape[r->ndim - 2] != b->steps || r->shape[r->ndim - 1] != b->n) {
        PyErr_SetString(PyExc_ValueError, "durations, rates: expected [P] or [M, P], and "
                                          "[P, N] or [M, P, N], P >= 1");
        return -1;
    }
    b->stride[B_DURATIONS] = b->stride[B_RATES] = 0;
    if (d->ndim == 2 && rows_fit(b, B_DURATIONS, b->steps) < 0)
        return -1;
    return r->ndim == 3 ? rows_fit(b, B_RATES, b->steps * b->n) : 0;
}

/* Whether input `i` has a point axis (the period's may not: [P], [P, N]). */
static int per_point(const batch *b, int i)
{
    return i < B_DURATIONS || b->in[i].ndim == (i == B_DURATIONS ? 2 : 3);
}

/* Every input as a float64 array of its shape: the spring's gives N, the first point axis
 * of other than 1 row gives M (else M = 1); the outputs. */
static int inputs(batch *b, PyObject *const *objs)
{
    Py_ssize_t any[2] = {-1, -1};
    for (int i = 0; i < B_ARRAYS; i++)
        if (kernel_get_buffer(objs[i], &b->in[i], -1, 'd', batch_names[i],
                              i >= B_DURATIONS ? 0 : batch_width[i] == W_ONE ? 1 : 2, any) < 0)
            return -1;
    b->n = b->in[B_SPRING].shape[1];
    if (b->n < 1) {
        PyErr_SetString(PyExc_ValueError, "spring: need at least one segment");
        return -1;
    }
    b->m = 1;
    for (int i = 0; i < B_ARRAYS; i++)
        if (per_point(b, i) && b->in[i].shape[0] != 1) {
            b->m = b->in[i].shape[0];
            break;
        }
    for (int i = 0; i < B_DURATIONS; i++) {
        Py_ssize_t width = batch_width[i] == W_N ? b->n : batch_width[i] == W_N1 ? b->n + 1 : 1;
        if (batch_width[i] != W_ONE && b->in[i].shape[1] != width) {
            PyErr_Format(PyExc_ValueError, "%s: rows of %zd, expected %zd", batch_names[i],
                         b->in[i].shape[1], width);
            return -1;
        }
        if (rows_fit(b, i, width) < 0)
            return -1;
    }
    if (period_shapes(b) < 0)
        return -1;
    for (int i = 0; i < B_ARRAYS; i++)
        b->v[i] = b->in[i].buf;
    for (int k = 0; k < O_ARRAYS; k++) {
        Py_ssize_t size = b->m * (batch_out[k].format == '?' ? 1 : 8);
        if ((b->bytes[k] = PyByteArray_FromStringAndSize(NULL, size)) == NULL)
            return -1;
        b->col[k] = PyByteArray_AS_STRING(b->bytes[k]);
    }
    return 0;
}

/* Point i's model and state into the solver, from the batch's columns; the first leg whose
 * friction bound its tension breaks (by more than its domain tolerance), or -1. */
static const double *row(const batch *b, int input, Py_ssize_t i)
{
    return b->v[input] + (size_t)i * b->stride[input];
}

static int load_point(cr_solver *sv, const batch *b, Py_ssize_t i, const settings *set)
{
    cr_model *m = &sv->model;
    cr_state *st = &sv->state;
    size_t n = (size_t)b->n, n1 = n + 1, dn = sizeof(double) * n, dn1 = sizeof(double) * n1;
    memcpy(m->a, row(b, B_SPRING, i), dn);
    memcpy(m->k, row(b, B_STIFFNESS, i), dn);
    memcpy(m->len, row(b, B_LENGTH, i), dn);
    memcpy(m->fp, row(b, B_FP, i), dn1);
    memcpy(m->fm, row(b, B_FM, i), dn1);
    cr_derive_model(m, *row(b, B_SNAP, i), set->tie, set->per_leg);
    memcpy(st->eps, row(b, B_EPS, i), dn);
    memcpy(st->legs, row(b, B_LEGS, i), dn1);
    memcpy(st->tension, row(b, B_TENSION, i), dn);
    memset(st->active, 0, sizeof(int) * n1);
    cr_mark_faces(m, st->active, st->tension, *row(b, B_DOMAIN, i));
    cr_fresh_start(sv);
    return cr_outside(m, st->tension, *row(b, B_DOMAIN, i));
}

static void store_row(batch *b, Py_ssize_t i, const cr_periodic_out *o, int unique)
{
    char **col = b->col;
    ((double *)col[O_DISPLACEMENT])[i] = o->displacement;
    col[O_PERIODIC][i] = (char)o->periodic;
    ((int64_t *)col[O_TO_PERIODIC])[i] = o->periods_to_periodic;
    ((int64_t *)col[O_EVENTS])[i] = o->events;
    ((double *)col[O_DISSIPATED])[i] = o->dissipated;
    ((double *)col[O_STROKE])[i] = o->stroke;
    ((double *)col[O_CONTRACTION])[i] = o->contraction;
    col[O_EXACT][i] = (char)o->orbit_exact;
    col[O_UNIQUE][i] = (char)unique;
    ((int64_t *)col[O_RUN])[i] = o->periods_run;
    ((int64_t *)col[O_OUTSIDE])[i] = 0;
}

/* Ctrl-C is honoured after every period of every point. */
static int signals(void *ctx, long long played)
{
    (void)ctx, (void)played;
    return PyErr_CheckSignals() < 0;
}

/* The solver of the last batch, kept for the next one of the same N: a batch of one point
 * (run_periodic) would otherwise spend more on allocating it than on its periods. `busy`:
 * a signal handler running inside a batch may start another, which makes its own. */
static cr_solver kept;
static int kept_ready, kept_busy;

static cr_status take_solver(cr_solver **sv, cr_solver *own, int n)
{
    if (!kept_busy && kept_ready && kept.model.n == n) {
        kept_busy = 1;
        *sv = &kept;
        return CR_OK;
    }
    if (!kept_busy) {
        if (kept_ready)
            cr_solver_free(&kept);
        kept_ready = 0;
        cr_status rc = cr_solver_new(&kept, n);
        if (rc != CR_OK)
            return rc;
        kept_ready = kept_busy = 1;
        *sv = &kept;
        return CR_OK;
    }
    *sv = own;
    return cr_solver_new(own, n);
}

static void give_back(cr_solver *sv)
{
    if (sv == &kept)
        kept_busy = 0;
    else
        cr_solver_free(sv);
}

/* Every point through one solver (its model and state loaded per point). */
static cr_status run(batch *b, const settings *set)
{
    cr_status rc = cr_check_durations(b->v[B_DURATIONS], (size_t)(b->in[B_DURATIONS].len / 8));
    if (rc != CR_OK || b->m == 0)
        return rc;
    cr_solver own, *sv;
    if ((rc = take_solver(&sv, &own, (int)b->n)) != CR_OK)
        return rc;
    sv->record = 0;
    sv->hooks.poll = signals;
    for (Py_ssize_t i = 0; rc == CR_OK && i < b->m; i++) {
        cr_period period = {row(b, B_DURATIONS, i), row(b, B_RATES, i), (size_t)b->steps,
                            set->max_periods, set->tol, set->exact};
        cr_periodic_out o = CR_PERIODIC_NONE;
        int bad = load_point(sv, b, i, set);
        if (bad < 0 && (rc = cr_run_periods(sv, &period, &o)) != CR_OK)
            break;
        store_row(b, i, &o, bad < 0 ? sv->state.unique : 1);
        ((int64_t *)b->col[O_OUTSIDE])[i] = bad + 1;
    }
    if (rc != CR_OK)
        kernel_raise_status(rc, &sv->model);
    give_back(sv);
    return rc;
}

/* Name -> memoryview of M items for every output; NULL on error. */
static PyObject *outputs(batch *b)
{
    PyObject *out = PyDict_New();
    for (int k = 0; out != NULL && k < O_ARRAYS; k++) {
        PyObject *view = PyMemoryView_FromObject(b->bytes[k]);
        PyObject *cast = view ? PyObject_CallMethod(view, "cast", "C", batch_out[k].format)
                              : NULL;
        Py_XDECREF(view);
        if (cast == NULL || PyDict_SetItemString(out, batch_out[k].name, cast) < 0)
            Py_CLEAR(out);
        Py_XDECREF(cast);
    }
    return out;
}

PyObject *kernel_periodic_batch(PyObject *module, PyObject *args, PyObject *kwds)
{
    (void)module;
    static char *names[] = {"spring", "stiffness", "rest_length", "friction_forward",
                            "friction_backward", "snap_tol", "domain_tol", "eps0", "legs0",
                            "tension0", "durations", "rates", "max_periods", "tol", "tie",
                            "max_contacts_per_leg", "exact", NULL};
    PyObject *objs[B_ARRAYS] = {NULL};
    settings set = {0, 0.0, 0.0, 0, 0};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "|$OOOOOOOOOOOOLddlp", names, &objs[0],
                                     &objs[1], &objs[2], &objs[3], &objs[4], &objs[5],
                                     &objs[6], &objs[7], &objs[8], &objs[9], &objs[10],
                                     &objs[11], &set.max_periods, &set.tol, &set.tie,
                                     &set.per_leg, &set.exact))
        return NULL;
    Py_ssize_t every = (Py_ssize_t)(sizeof(names) / sizeof(*names)) - 1;
    if (kwds == NULL || PyDict_GET_SIZE(kwds) != every) {
        PyErr_SetString(PyExc_TypeError, "periodic_batch: every argument, by keyword");
        return NULL;
    }
    if (set.max_periods < 1 || set.per_leg < 1 || set.per_leg > 1000) {
        PyErr_SetString(PyExc_ValueError,
                        "periodic_batch: max_periods >= 1, 1 to 1000 contacts per leg");
        return NULL;
    }
    batch b;
    memset(&b, 0, sizeof(b));
    PyObject *result = NULL;
    if (inputs(&b, objs) == 0) {
        cr_status rc = run(&b, &set);
        if (rc == CR_OK)
            result = outputs(&b);
        else if (!PyErr_Occurred())
            kernel_raise_status(rc, NULL);
    }
    release(&b);
    return result;
}
