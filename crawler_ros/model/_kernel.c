/*
 * The exact solver of the crawler model: the one implementation in the package.
 *
 * Read it as the model (docs/model.md) in code, top to bottom:
 *   polytope    the stasis domain K, through each leg's friction bounds (`Model.lower`,
 *               `Model.upper`) and `snap()`, which puts a leg on a face of K it has reached
 *   projection  `project()`: the elastic predictor projected onto the tangent cone of K,
 *               solved as an LCP on the active faces for the leg velocities (Murty's
 *               least-index principal pivoting, Thomas solves on the chain Laplacian, the
 *               least-squares rule when every leg is on a bound)
 *   evolution   `advance()`: the face-to-face walk under a constant rate (exact contact
 *               times, ties, the position snap), energy and dissipation
 *   events      `record_slip()`: slip changes as columns (time, leg, before, after)
 *   schedules   `play()`: a flat list of steps or a program of nested repeats, expanded here
 *   periodic    `run_periods()`: whole periods until the state repeats up to a translation,
 *               for one crawler (`Solver.periodic`) or many of one N in one call
 *               (`Solver.periodic_batch`, which also sets up each point's model, initial
 *               tension, its check against K and its faces: `mark_faces()`, `outside()`, the
 *               rules of `StasisDomain.active`/`check`, compared bit for bit with the Python
 *               set-up in test/test_model_periodic.py)
 *
 * The Python package keeps the concepts that are not the algorithm (parameters, the stasis
 * domain's geometry, regimes, schedules) and binds this file in `evolution.py`. An
 * independent Python implementation of the same algorithm lives in test/oracle/ and the
 * tests compare both exactly.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static PyObject *str_duration, *str_eps_rate;   /* attribute names of a step */
static PyObject *bound_members, *slip_members;   /* (-1, 0, +1) as Python enum members */

/* Pivots allowed before the exhaustive search: 2^active + 2, capped at 2^30 + 2 (the oracle
 * uses the same rule). Murty's method ends far sooner on the P-matrices of a crawler. */
static long pivot_budget(int active) { return (1L << (active < 30 ? active : 30)) + 2; }

typedef struct {
    int n;   /* segments */
    int n1;  /* legs */
    double *a, *k, *len, *fp, *fm, *lower, *upper, *diag;
    double snap_tol, tie, stiffest; /* stiffest: max(diag), the velocity tolerance's scale */
    long max_contacts_per_leg, max_contacts;
} Model;

typedef struct {
    /* one projection: the constant-rate motion for an active set and epsdot */
    double *udot, *tdot, *w;
    int *active;  /* faces still active afterwards */
    int unique;
    double dissipation;
} Motion;

typedef struct {
    double *q, *cp, *dp, *x, *udot, *w;
    int *sliding, *order, *on, *combo;
} Scratch;

typedef struct {
    double time, work, dissipated;
    long long event_count;
    int unique_now, unique;
    double *eps, *legs, *tension, *velocity, *eps_rate;
    int *active, *slip;
} State;

typedef struct {
    double *time;
    int32_t *leg;
    int8_t *before, *after;
    Py_ssize_t len, cap;
} EventColumns;

typedef struct {
    PyObject_HEAD
    Model m;
    Scratch s;
    Motion mo;
    State st;
    EventColumns ev;
    int record;
    int *slip, *hits, *faces;  /* per-stretch scratch of advance() */
    double *rate;              /* the rate of the step being played */
    double *mark_legs, *mark_eps, *mark_tension; /* state at the last period boundary */
    void *block;
    PyObject *on_segment;      /* borrowed while a call runs */
    int busy;                  /* a call that can run Python callbacks is under way */
} Solver;

/* -- reading and writing Python values ------------------------------------------------------ */

static int read_vector(PyObject *seq, double *out, Py_ssize_t len, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    int rc = 0;
    if (PySequence_Fast_GET_SIZE(fast) != len) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", what, len,
                     PySequence_Fast_GET_SIZE(fast));
        rc = -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; rc == 0 && i < len; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred())
            rc = -1;
    }
    Py_DECREF(fast);
    return rc;
}

static int read_ints(PyObject *seq, int *out, Py_ssize_t len, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    int rc = 0;
    if (PySequence_Fast_GET_SIZE(fast) != len) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", what, len,
                     PySequence_Fast_GET_SIZE(fast));
        rc = -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; rc == 0 && i < len; i++) {
        long v = PyLong_AsLong(items[i]);
        if (v == -1 && PyErr_Occurred())
            rc = -1;
        else if (v < -1 || v > 1) {
            PyErr_Format(PyExc_ValueError, "%s: values must be -1, 0 or 1", what);
            rc = -1;
        }
        out[i] = (int)v;
    }
    Py_DECREF(fast);
    return rc;
}

static PyObject *float_list(const double *values, Py_ssize_t len)
{
    PyObject *t = PyList_New(len);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < len; i++) {
        PyObject *f = PyFloat_FromDouble(values[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyList_SET_ITEM(t, i, f);
    }
    return t;
}

static PyObject *float_tuple(const double *values, Py_ssize_t len)
{
    PyObject *t = PyTuple_New(len);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < len; i++) {
        PyObject *f = PyFloat_FromDouble(values[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* A tuple of the enum members for -1/0/+1 (plain ints before `members()` was called). */
static PyObject *member_tuple(PyObject *members, const int *values, Py_ssize_t len)
{
    PyObject *t = PyTuple_New(len);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < len; i++) {
        PyObject *v;
        if (members != NULL) {
            v = PyTuple_GET_ITEM(members, values[i] + 1);
            Py_INCREF(v);
        } else if ((v = PyLong_FromLong(values[i])) == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, v);
    }
    return t;
}

/* A C-contiguous buffer of `count` 8-byte items of format `kind` ('d' or 'q'); `flags` adds
 * PyBUF_WRITABLE for output columns. */
static int get_buffer_as(PyObject *obj, Py_buffer *view, Py_ssize_t count, char kind,
                         const char *what, int flags)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | flags) < 0)
        return -1;
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@')
        f++;
    int ok = view->itemsize == 8 && f[1] == '\0' &&
             (kind == 'd' ? f[0] == 'd' : (f[0] == 'q' || f[0] == 'l'));
    if (!ok || (count >= 0 && view->len != count * 8)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd %s values", what, count,
                     kind == 'd' ? "float64" : "int64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t count, char kind,
                      const char *what)
{
    return get_buffer_as(obj, view, count, kind, what, 0);
}

/* -- projection: the LCP on the active faces ------------------------------------------------ */

/* Solve M_PP udot_P = -q_P by the Thomas algorithm; P = legs with sliding[j], ascending. */
static void velocities(const Model *m, Scratch *s, const int *sliding, double *udot)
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
static void rates_of(const Model *m, const double *q, const double *udot, double *w)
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

/* The first leg on a bound that breaks complementarity, or -1. */
static int violation(const int *on, int non, const int *sliding, const int *active,
                     const double *udot, const double *w, double vtol, double ftol)
{
    for (int i = 0; i < non; i++) {
        int j = on[i];
        double sgn = (double)active[j];
        if ((sliding[j] && sgn * udot[j] < -vtol) || (!sliding[j] && sgn * w[j] < -ftol))
            return j;
    }
    return -1;
}

static int solved(const Model *m, Scratch *s, const int *on, int non, const int *active,
                  double vtol, double ftol)
{
    velocities(m, s, s->sliding, s->udot);
    rates_of(m, s->q, s->udot, s->w);
    return violation(on, non, s->sliding, active, s->udot, s->w, vtol, ftol);
}

/* The motion on active set `active` under distortion rate `epsdot`, into `out`. */
static int project(const Model *m, Scratch *s, const int *active, const double *epsdot,
                   Motion *out)
{
    int n = m->n, n1 = m->n1, non = 0, found = 0;
    double *q = s->q;
    for (int j = 0; j < n1; j++) {
        double hi = (j < n) ? m->k[j] * epsdot[j] : 0.0;
        double lo = (j >= 1) ? m->k[j - 1] * epsdot[j - 1] : 0.0;
        q[j] = hi - lo;
    }
    double scale = 0.0;
    for (int i = 0; i < n; i++)
        scale += fabs(m->k[i] * epsdot[i]);
    double ftol = 1e-12 * scale;
    /* a velocity error v changes a force rate by at most max(diag) * v: keep that <= ftol */
    double vtol = ftol / m->stiffest;
    for (int j = 0; j < n1; j++) {
        s->sliding[j] = 0;
        if (active[j])
            s->on[non++] = j;
    }
    int everything = non == n1;

    if (non == 0) { /* inside K: stasis, the tension follows the elastic predictor */
        for (int j = 0; j < n1; j++) {
            s->udot[j] = 0.0;
            s->w[j] = q[j];
        }
        found = 1;
    } else if (!everything) {
        /* Murty's least-index principal pivoting: finite for P-matrices */
        long budget = pivot_budget(non);
        for (long it = 0; it < budget; it++) {
            int bad = solved(m, s, s->on, non, active, vtol, ftol);
            if (bad < 0) {
                found = 1;
                break;
            }
            s->sliding[bad] ^= 1;
        }
    }
    if (!found) {
        /* every leg on a bound (or pivoting stalled): proper subsets of `on`, smallest
         * first, each size in lexicographic order */
        for (int size = 0; size < n1 && !found; size++) {
            if (size > non)
                break;
            for (int i = 0; i < size; i++)
                s->combo[i] = i;
            for (;;) {
                for (int j = 0; j < n1; j++)
                    s->sliding[j] = 0;
                for (int i = 0; i < size; i++)
                    s->sliding[s->on[s->combo[i]]] = 1;
                if (solved(m, s, s->on, non, active, vtol, ftol) < 0) {
                    found = 1;
                    break;
                }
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
    }
    if (!found) { /* excluded by the theory, kept as a guard */
        PyErr_SetString(PyExc_RuntimeError, "sliding LCP unsolved");
        return -1;
    }

    double *udot = out->udot, *w = out->w;
    memcpy(udot, s->udot, sizeof(double) * n1);
    memcpy(w, s->w, sizeof(double) * n1);
    out->unique = 1;
    if (everything) {
        /* all legs on a bound: udot + c is admissible for c in [lo, hi]; least squares */
        double lo = -INFINITY, hi = INFINITY;
        for (int j = 0; j < n1; j++) {
            int b = active[j];
            if ((double)b * w[j] > ftol) { /* leaving its bound: must not slide */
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
        if (!(hi - lo <= vtol)) {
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
            out->unique = 0;
        }
    }
    for (int j = 0; j < n1; j++) {
        if (fabs(udot[j]) <= vtol)
            udot[j] = 0.0;
        int b = active[j];
        out->active[j] = (b && udot[j] == 0.0 && (double)b * w[j] > ftol) ? 0 : b;
    }
    for (int i = 0; i < n; i++)
        out->tdot[i] = m->a[i] * (udot[i + 1] - udot[i]) - m->k[i] * epsdot[i];
    double dissipation = 0.0;
    for (int j = 0; j < n1; j++)
        dissipation += (udot[j] > 0.0) ? m->fp[j] * udot[j] : -m->fm[j] * udot[j];
    out->dissipation = dissipation;
    return 0;
}

/* -- polytope: legs that have reached a face of K ------------------------------------------- */

/* Put on its face every leg not yet on one whose friction force F_j = T_{j-1} - T_j is on a
 * bound within `tol` (the forward bound first, as StasisDomain.active orders them). */
static void mark_faces(const Model *m, int *active, const double *tension, double tol)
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

/* The first leg whose friction force lies outside its bounds by more than `tol`, or -1: the
 * rule of StasisDomain.check, for the batch's initial states. */
static int outside(const Model *m, const double *tension, double tol)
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

/* Put on its face every leg whose friction force is on a bound (within snap_tol): contacts
 * that coincide in exact arithmetic arrive a few ulps apart in floating point. */
static void snap(const Model *m, int *active, const double *tension)
{
    mark_faces(m, active, tension, m->snap_tol);
}

/* -- events: slip changes, as columns ------------------------------------------------------- */

static int grow_events(EventColumns *ev)
{
    Py_ssize_t cap = ev->cap ? 2 * ev->cap : 1024;
    double *t = PyMem_Realloc(ev->time, (size_t)cap * sizeof(double));
    if (t == NULL)
        return -1;
    ev->time = t;
    int32_t *l = PyMem_Realloc(ev->leg, (size_t)cap * sizeof(int32_t));
    if (l == NULL)
        return -1;
    ev->leg = l;
    int8_t *b = PyMem_Realloc(ev->before, (size_t)cap);
    if (b == NULL)
        return -1;
    ev->before = b;
    int8_t *a = PyMem_Realloc(ev->after, (size_t)cap);
    if (a == NULL)
        return -1;
    ev->after = a;
    ev->cap = cap;
    return 0;
}

static int record_slip(Solver *self, const int *slip)
{
    State *st = &self->st;
    EventColumns *ev = &self->ev;
    for (int j = 0; j < self->m.n1; j++) {
        if (slip[j] == st->slip[j])
            continue;
        st->event_count++;
        if (self->record) {
            if (ev->len == ev->cap && grow_events(ev) < 0) {
                PyErr_NoMemory();
                return -1;
            }
            ev->time[ev->len] = st->time;
            ev->leg[ev->len] = j;
            ev->before[ev->len] = (int8_t)st->slip[j];
            ev->after[ev->len] = (int8_t)slip[j];
            ev->len++;
        }
        st->slip[j] = slip[j];
    }
    return 0;
}

/* -- evolution: the face-to-face walk ------------------------------------------------------- */

static int sign_of(double v) { return (v > 0.0) - (v < 0.0); }

/* Hold `rate` for `duration`, exactly: project, find the first face the tension ray meets,
 * move there, repeat. Calls `self->on_segment(t0)` after each stretch when set. */
static int advance(Solver *self, const double *rate, double duration)
{
    const Model *m = &self->m;
    Motion *mo = &self->mo;
    State *st = &self->st;
    int n = m->n, n1 = m->n1;
    int *slip = self->slip, *hits = self->hits, *faces = self->faces;
    memcpy(st->eps_rate, rate, sizeof(double) * n);
    if (duration == 0.0)
        return 0;
    double remaining = duration;
    for (long it = 0; it < m->max_contacts; it++) {
        if (project(m, &self->s, st->active, rate, mo) < 0)
            return -1;
        /* the first face the tension ray meets: F_j(t) = F_j + t w_j reaches a bound */
        double hit_time = INFINITY;
        int nhits = 0;
        for (int j = 0; j < n1; j++) {
            double wj = mo->w[j];
            if (mo->active[j] || wj == 0.0)
                continue;
            double bound = (wj > 0.0) ? m->fm[j] : -m->fp[j];
            int face = (wj > 0.0) ? -1 : 1;
            double fj = (j ? st->tension[j - 1] : 0.0) - (j < n ? st->tension[j] : 0.0);
            double dt = (bound - fj) / wj;
            if (dt < 0.0) /* already on (round-off beyond) the bound */
                dt = 0.0;
            if (dt < hit_time * (1.0 - m->tie)) {
                hit_time = dt;
                nhits = 0;
                hits[nhits] = j;
                faces[nhits++] = face;
            } else if (dt <= hit_time * (1.0 + m->tie)) {
                hits[nhits] = j;
                faces[nhits++] = face;
            }
        }
        double step = (hit_time <= remaining) ? hit_time : remaining;
        if (step > 0.0) {
            int changed = 0;
            for (int j = 0; j < n1; j++) {
                slip[j] = sign_of(mo->udot[j]);
                changed |= slip[j] != st->slip[j];
            }
            if (changed && record_slip(self, slip) < 0)
                return -1;
            memcpy(st->velocity, mo->udot, sizeof(double) * n1);
            st->unique_now = mo->unique;
            if (!mo->unique)
                st->unique = 0;
            double work = 0.0;
            for (int i = 0; i < n; i++) {
                double c = -m->len[i] * rate[i], td = mo->tdot[i];
                if (rate[i] == 0.0 && td == 0.0)
                    continue;
                double t0 = st->tension[i];
                work += c * (t0 + 0.5 * td * step);
                st->tension[i] = t0 + td * step;
                st->eps[i] += rate[i] * step;
            }
            for (int j = 0; j < n1; j++)
                if (mo->udot[j] != 0.0)
                    st->legs[j] += mo->udot[j] * step;
            st->work += work * step;
            st->dissipated += mo->dissipation * step;
            st->time += step;
            if (self->on_segment != NULL) {
                PyObject *r = PyObject_CallFunction(self->on_segment, "d", st->time - step);
                if (r == NULL)
                    return -1;
                Py_DECREF(r);
            }
        }
        remaining -= step;
        memcpy(st->active, mo->active, sizeof(int) * n1);
        if (hit_time > step)
            return 0;
        for (int h = 0; h < nhits; h++)
            st->active[hits[h]] = faces[h];
        snap(m, st->active, st->tension);
        if (remaining <= 0.0)
            return 0;
    }
    PyErr_Format(PyExc_RuntimeError, "more than %ld face contacts per leg in one interval",
                 m->max_contacts_per_leg);
    return -1;
}

/* -- schedules: where the next step comes from ---------------------------------------------- */

typedef struct {
    /* either a list of Step-like objects ... */
    PyObject **items;
    /* ... or columns (durations[m], rates[m * n]) and an optional program of repeats */
    const double *durations, *rates;
    const int64_t *ops;
    Py_ssize_t count, pc, nops;
    int64_t *frames; /* per open repeat: start, end, remaining */
    Py_ssize_t depth, max_depth;
} Source;

enum { SOURCE_END = 0, SOURCE_STEP = 1, SOURCE_BAD_LENGTH = 2, SOURCE_ERROR = -1 };

/* A program is a sequence of ops: i >= 0 plays step i; -1, count, length repeats the next
 * `length` ops `count` times (repeats nest). */
static int next_step(Source *src, int n, double *duration, double *rate)
{
    if (src->items != NULL) {
        if (src->pc >= src->count)
            return SOURCE_END;
        PyObject *item = src->items[src->pc];
        PyObject *d = PyObject_GetAttr(item, str_duration);
        if (d == NULL)
            return SOURCE_ERROR;
        *duration = PyFloat_AsDouble(d);
        Py_DECREF(d);
        if (*duration == -1.0 && PyErr_Occurred())
            return SOURCE_ERROR;
        PyObject *r = PyObject_GetAttr(item, str_eps_rate);
        if (r == NULL)
            return SOURCE_ERROR;
        int length_ok = PyTuple_Check(r) && PyTuple_GET_SIZE(r) == n;
        if (length_ok)
            for (Py_ssize_t i = 0; i < n; i++)
                rate[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(r, i));
        Py_DECREF(r);
        if (PyErr_Occurred())
            return SOURCE_ERROR;
        if (!length_ok)
            return SOURCE_BAD_LENGTH;
        src->pc++;
        return SOURCE_STEP;
    }
    Py_ssize_t index;
    if (src->ops == NULL) {
        if (src->pc >= src->count)
            return SOURCE_END;
        index = src->pc++;
    } else {
        for (;;) {
            if (src->depth > 0 && src->pc == src->frames[3 * src->depth - 2]) {
                int64_t *f = src->frames + 3 * (src->depth - 1);
                if (--f[2] > 0)
                    src->pc = (Py_ssize_t)f[0];
                else
                    src->depth--;
                continue;
            }
            if (src->pc >= src->nops)
                return SOURCE_END;
            int64_t op = src->ops[src->pc];
            if (op >= 0) {
                if (op >= src->count) {
                    PyErr_SetString(PyExc_ValueError, "program: step index out of range");
                    return SOURCE_ERROR;
                }
                src->pc++;
                index = (Py_ssize_t)op;
                break;
            }
            int64_t limit = src->depth ? src->frames[3 * src->depth - 2] : src->nops;
            if (op != -1 || src->pc + 2 >= src->nops || src->ops[src->pc + 1] < 0 ||
                src->ops[src->pc + 2] < 0 ||
                src->ops[src->pc + 2] > limit - (src->pc + 3)) {
                PyErr_SetString(PyExc_ValueError, "program: malformed repeat");
                return SOURCE_ERROR;
            }
            int64_t start = src->pc + 3, end = start + src->ops[src->pc + 2];
            int64_t times = src->ops[src->pc + 1];
            if (times == 0 || end == start) {
                src->pc = (Py_ssize_t)end;
                continue;
            }
            if (src->depth == src->max_depth) {
                PyErr_SetString(PyExc_ValueError, "program: repeats nested too deep");
                return SOURCE_ERROR;
            }
            int64_t *f = src->frames + 3 * src->depth++;
            f[0] = start;
            f[1] = end;
            f[2] = times;
            src->pc = (Py_ssize_t)start;
        }
    }
    *duration = src->durations[index];
    memcpy(rate, src->rates + (size_t)index * (size_t)n, sizeof(double) * (size_t)n);
    return SOURCE_STEP;
}

/* Play every step of `src`, at most `limit` (< 0: no limit). Every `every` steps: Ctrl-C is
 * honoured (the state is left at a step boundary) and `on_progress(played)` is called.
 * Sets *bad_length when a step's eps_rate has another length than N (play stops before it). */
static int play(Solver *self, Source *src, long long limit, PyObject *on_progress,
                long long every, long long *played, int *bad_length)
{
    double duration;
    *bad_length = 0;
    for (;;) {
        if (limit >= 0 && *played >= limit)
            return 0;
        int got = next_step(src, self->m.n, &duration, self->rate);
        if (got == SOURCE_END)
            return 0;
        if (got == SOURCE_ERROR)
            return -1;
        if (got == SOURCE_BAD_LENGTH) {
            *bad_length = 1;
            return 0;
        }
        if (advance(self, self->rate, duration) < 0)
            return -1;
        ++*played;
        if (*played % every == 0) {
            if (PyErr_CheckSignals() < 0)
                return -1;
            if (on_progress != NULL && on_progress != Py_None) {
                PyObject *r = PyObject_CallFunction(on_progress, "L", *played);
                if (r == NULL)
                    return -1;
                Py_DECREF(r);
            }
        }
    }
}

/* -- the Solver type ------------------------------------------------------------------------ */

static void derive_model(Model *m, double snap_tol, double tie, long per_leg);

static int load_model(Solver *self, PyObject *spring, PyObject *stiffness, PyObject *length,
                      PyObject *fp, PyObject *fm, double snap_tol, double tie,
                      long per_leg)
{
    Model *m = &self->m;
    Py_ssize_t n = m->n, n1 = m->n1;
    if (read_vector(spring, m->a, n, "spring") < 0 ||
        read_vector(stiffness, m->k, n, "stiffness") < 0 ||
        read_vector(length, m->len, n, "rest_length") < 0 ||
        read_vector(fp, m->fp, n1, "friction_forward") < 0 ||
        read_vector(fm, m->fm, n1, "friction_backward") < 0)
        return -1;
    derive_model(m, snap_tol, tie, per_leg);
    return 0;
}

/* The quantities every model derives from a, k, len, fp, fm (whichever way they were set). */
static void derive_model(Model *m, double snap_tol, double tie, long per_leg)
{
    int n = m->n, n1 = m->n1;
    m->stiffest = 0.0;
    for (int j = 0; j < n1; j++) {
        m->lower[j] = -m->fp[j];
        m->upper[j] = m->fm[j];
        /* diag[j] = a[j-1] + a[j], the diagonal of the chain Laplacian D A D^T */
        m->diag[j] = ((j >= 1) ? m->a[j - 1] : 0.0) + ((j < n) ? m->a[j] : 0.0);
        if (m->diag[j] > m->stiffest)
            m->stiffest = m->diag[j];
    }
    m->snap_tol = snap_tol;
    m->tie = tie;
    m->max_contacts_per_leg = per_leg;
    m->max_contacts = per_leg * n1 + 2;
}

static void Solver_dealloc(Solver *self)
{
    PyMem_Free(self->block);
    PyMem_Free(self->ev.time);
    PyMem_Free(self->ev.leg);
    PyMem_Free(self->ev.before);
    PyMem_Free(self->ev.after);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int Solver_init(Solver *self, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"spring", "stiffness", "rest_length", "friction_forward",
                            "friction_backward", "snap_tol", "tie", "max_contacts_per_leg",
                            NULL};
    PyObject *spring, *stiffness, *length, *fp, *fm;
    double snap_tol, tie;
    long per_leg;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOOddl", names, &spring, &stiffness,
                                     &length, &fp, &fm, &snap_tol, &tie, &per_leg))
        return -1;
    if (self->block != NULL) {
        PyErr_SetString(PyExc_TypeError, "Solver: already initialised");
        return -1;
    }
    Py_ssize_t n = PyObject_Length(spring);
    if (n < 0)
        return -1;
    if (n < 1 || n > 100000 || per_leg < 1 || per_leg > 1000) {
        PyErr_SetString(PyExc_ValueError, "Solver: 1 to 100000 segments, 1 to 1000 contacts");
        return -1;
    }
    int n1 = (int)n + 1;
    /* one block for every array: model 8, scratch 6, motion 3, state 5, rate 1, marks 3 */
    size_t doubles = 26 * (size_t)n1;
    size_t ints = 10 * (size_t)n1; /* scratch 4, motion 1, state 2, advance 3 */
    char *block = PyMem_Calloc(1, doubles * sizeof(double) + ints * sizeof(int));
    if (block == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    self->block = block;
    double *d = (double *)block;
    int *iv = (int *)(d + doubles);
    Model *m = &self->m;
    m->n = (int)n;
    m->n1 = n1;
    m->a = d; m->k = d + n1; m->len = d + 2 * n1; m->fp = d + 3 * n1; m->fm = d + 4 * n1;
    m->lower = d + 5 * n1; m->upper = d + 6 * n1; m->diag = d + 7 * n1;
    Scratch s = {d + 8 * n1, d + 9 * n1, d + 10 * n1, d + 11 * n1, d + 12 * n1, d + 13 * n1,
                 iv, iv + n1, iv + 2 * n1, iv + 3 * n1};
    self->s = s;
    Motion mo = {d + 14 * n1, d + 15 * n1, d + 16 * n1, iv + 4 * n1, 1, 0.0};
    self->mo = mo;
    State st = {0.0, 0.0, 0.0, 0, 1, 1, d + 17 * n1, d + 18 * n1, d + 19 * n1, d + 20 * n1,
                d + 21 * n1, iv + 5 * n1, iv + 6 * n1};
    self->st = st;
    self->rate = d + 22 * n1;
    self->mark_legs = d + 23 * n1;
    self->mark_eps = d + 24 * n1;
    self->mark_tension = d + 25 * n1;
    self->slip = iv + 7 * n1;
    self->hits = iv + 8 * n1;
    self->faces = iv + 9 * n1;
    self->record = 1;
    return load_model(self, spring, stiffness, length, fp, fm, snap_tol, tie, per_leg);
}

static int ready(Solver *self)
{
    if (self->block == NULL) {
        PyErr_SetString(PyExc_TypeError, "Solver: not initialised");
        return 0;
    }
    return 1;
}

/* ready() for calls that change the state: refused from inside a callback of another. */
static int idle(Solver *self)
{
    if (!ready(self))
        return 0;
    if (self->busy) {
        PyErr_SetString(PyExc_RuntimeError,
                        "Solver: the state cannot change from inside a callback of a run");
        return 0;
    }
    return 1;
}

static PyObject *Solver_set_model(Solver *self, PyObject *args)
{
    PyObject *spring, *stiffness, *length, *fp, *fm;
    double snap_tol, tie;
    long per_leg;
    if (!idle(self) || !PyArg_ParseTuple(args, "OOOOOddl", &spring, &stiffness, &length, &fp,
                                          &fm, &snap_tol, &tie, &per_leg))
        return NULL;
    if (per_leg < 1 || per_leg > 1000) {
        PyErr_SetString(PyExc_ValueError, "set_model: 1 to 1000 contacts per leg");
        return NULL;
    }
    if (load_model(self, spring, stiffness, length, fp, fm, snap_tol, tie, per_leg) < 0)
        return NULL;
    Py_RETURN_NONE;
}

/* Time, energy, events, slips and rates cleared: the start of a run from the state set. */
static void fresh_start(Solver *self)
{
    State *st = &self->st;
    st->time = st->work = st->dissipated = 0.0;
    st->event_count = 0;
    st->unique_now = st->unique = 1;
    for (int j = 0; j < self->m.n1; j++) {
        st->slip[j] = 0;
        st->velocity[j] = 0.0;
    }
    for (int i = 0; i < self->m.n; i++)
        st->eps_rate[i] = 0.0;
    self->ev.len = 0;
}

/* reset(eps, legs, tension, active): a fresh start (time, energy, events cleared). */
static PyObject *Solver_reset(Solver *self, PyObject *args)
{
    PyObject *eps, *legs, *tension, *active;
    if (!idle(self) || !PyArg_ParseTuple(args, "OOOO", &eps, &legs, &tension, &active))
        return NULL;
    State *st = &self->st;
    int n = self->m.n, n1 = self->m.n1;
    if (read_vector(eps, st->eps, n, "eps") < 0 || read_vector(legs, st->legs, n1, "legs") < 0 ||
        read_vector(tension, st->tension, n, "tension") < 0 ||
        read_ints(active, st->active, n1, "active") < 0)
        return NULL;
    fresh_start(self);
    Py_RETURN_NONE;
}

/* set_tension(tension, active): after new parameters, the same legs and eps. */
static PyObject *Solver_set_tension(Solver *self, PyObject *args)
{
    PyObject *tension, *active;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO", &tension, &active))
        return NULL;
    double *t = self->rate; /* scratch: nothing is changed unless both read */
    int *a = self->slip;
    if (read_vector(tension, t, self->m.n, "tension") < 0 ||
        read_ints(active, a, self->m.n1, "active") < 0)
        return NULL;
    memcpy(self->st.tension, t, sizeof(double) * self->m.n);
    memcpy(self->st.active, a, sizeof(int) * self->m.n1);
    Py_RETURN_NONE;
}

/* advance(eps_rate, duration, on_segment=None) */
static PyObject *Solver_advance(Solver *self, PyObject *args)
{
    PyObject *rate, *on_segment = Py_None;
    double duration;
    if (!idle(self) || !PyArg_ParseTuple(args, "Od|O", &rate, &duration, &on_segment))
        return NULL;
    if (read_vector(rate, self->rate, self->m.n, "eps_rate") < 0)
        return NULL;
    if (!(duration >= 0.0) || !isfinite(duration)) {
        PyErr_SetString(PyExc_ValueError, "duration: must be finite and >= 0");
        return NULL;
    }
    self->on_segment = (on_segment == Py_None) ? NULL : on_segment;
    self->busy = 1;
    int rc = advance(self, self->rate, duration);
    self->busy = 0;
    self->on_segment = NULL;
    if (rc < 0)
        return NULL;
    Py_RETURN_NONE;
}

static PyObject *finish_play(Solver *self, int rc, long long played, int bad_length)
{
    self->on_segment = NULL;
    self->busy = 0;
    if (rc < 0)
        return NULL;
    return Py_BuildValue("LO", played, bad_length ? Py_True : Py_False);
}

/* run_steps(steps, on_progress=None, every=4096, on_segment=None) -> (played, bad_length)
 * `steps`: a list or tuple of objects with `duration` and `eps_rate` (a tuple). */
static PyObject *Solver_run_steps(Solver *self, PyObject *args)
{
    PyObject *steps, *on_progress = Py_None, *on_segment = Py_None;
    long long every = 4096;
    if (!idle(self) || !PyArg_ParseTuple(args, "O|OLO", &steps, &on_progress, &every,
                                          &on_segment))
        return NULL;
    if (!PyList_Check(steps) && !PyTuple_Check(steps)) {
        PyErr_SetString(PyExc_TypeError, "steps: expected a list or tuple");
        return NULL;
    }
    if (every < 1)
        every = 1;
    /* a private copy of the item pointers: a callback may change the list */
    PyObject *fast = PySequence_Tuple(steps);
    if (fast == NULL)
        return NULL;
    Source src = {0};
    src.items = PySequence_Fast_ITEMS(fast);
    src.count = PyTuple_GET_SIZE(fast);
    long long played = 0;
    int bad = 0;
    self->on_segment = (on_segment == Py_None) ? NULL : on_segment;
    self->busy = 1;
    int rc = play(self, &src, -1, on_progress, every, &played, &bad);
    Py_DECREF(fast);
    return finish_play(self, rc, played, bad);
}

/* run_program(durations, rates, ops=None, on_progress=None, every=4096, limit=-1,
 *             on_segment=None) -> (played, False)
 * `durations`: float64[m]; `rates`: float64[m * N]; `ops`: int64 program (see next_step) or
 * None to play the m steps in order. */
static PyObject *Solver_run_program(Solver *self, PyObject *args)
{
    PyObject *dur_o, *rates_o, *ops_o = Py_None, *on_progress = Py_None,
             *on_segment = Py_None;
    long long every = 4096, limit = -1;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO|OOLLO", &dur_o, &rates_o, &ops_o,
                                          &on_progress, &every, &limit, &on_segment))
        return NULL;
    if (every < 1)
        every = 1;
    Py_buffer dur, rates, ops;
    if (get_buffer(dur_o, &dur, -1, 'd', "durations") < 0)
        return NULL;
    Py_ssize_t m = dur.len / 8;
    if (get_buffer(rates_o, &rates, m * self->m.n, 'd', "rates") < 0) {
        PyBuffer_Release(&dur);
        return NULL;
    }
    Source src = {0};
    src.durations = dur.buf;
    src.rates = rates.buf;
    src.count = m;
    int have_ops = ops_o != Py_None;
    if (have_ops) {
        if (get_buffer(ops_o, &ops, -1, 'q', "ops") < 0) {
            PyBuffer_Release(&dur);
            PyBuffer_Release(&rates);
            return NULL;
        }
        src.ops = ops.buf;
        src.nops = ops.len / 8;
        src.max_depth = src.nops / 3 + 1;
        src.frames = PyMem_Malloc(sizeof(int64_t) * 3 * (size_t)src.max_depth);
        if (src.frames == NULL) {
            PyBuffer_Release(&dur);
            PyBuffer_Release(&rates);
            PyBuffer_Release(&ops);
            return PyErr_NoMemory();
        }
    }
    for (Py_ssize_t i = 0; i < m; i++) {
        if (!(src.durations[i] >= 0.0) || !isfinite(src.durations[i])) {
            PyErr_SetString(PyExc_ValueError, "durations: must be finite and >= 0");
            limit = 0;
            break;
        }
    }
    long long played = 0;
    int bad = 0, rc = PyErr_Occurred() ? -1 : 0;
    self->on_segment = (on_segment == Py_None) ? NULL : on_segment;
    self->busy = 1;
    if (rc == 0)
        rc = play(self, &src, limit, on_progress, every, &played, &bad);
    PyBuffer_Release(&dur);
    PyBuffer_Release(&rates);
    if (have_ops) {
        PyBuffer_Release(&ops);
        PyMem_Free(src.frames);
    }
    return finish_play(self, rc, played, bad);
}

/* -- periodic: whole periods until the state repeats --------------------------------------- */

static void mark(Solver *self)
{
    memcpy(self->mark_legs, self->st.legs, sizeof(double) * self->m.n1);
    memcpy(self->mark_eps, self->st.eps, sizeof(double) * self->m.n);
    memcpy(self->mark_tension, self->st.tension, sizeof(double) * self->m.n);
}

static int close_to(double a, double b, double tol)
{
    return fabs(a - b) <= tol * fmax(1.0, fmax(fabs(a), fabs(b)));
}

/* Is the state the marked one up to a common translation of the legs (relative `tol`)? Shapes
 * z_i = u_{i+1} - u_i are compared relative to the body length, tensions to the largest
 * friction bound, eps to 1. */
static int repeats_mark(Solver *self, double tol)
{
    const Model *m = &self->m;
    const State *st = &self->st;
    double body = 0.0, force = 0.0;
    for (int i = 0; i < m->n; i++)
        body += m->len[i];
    for (int j = 0; j < m->n1; j++)
        force = fmax(force, fmax(m->fp[j], m->fm[j]));
    for (int i = 0; i < m->n; i++) {
        double z = st->legs[i + 1] - st->legs[i];
        double z0 = self->mark_legs[i + 1] - self->mark_legs[i];
        if (!close_to(z / body, z0 / body, tol) || !close_to(st->eps[i], self->mark_eps[i], tol) ||
            !close_to(st->tension[i] / force, self->mark_tension[i] / force, tol))
            return 0;
    }
    return 1;
}

typedef struct {
    long long periods, periodic_at, events; /* periodic_at: -1 if never */
    double displacement, dissipated;        /* over the last period run */
} PeriodicOut;

/* Play the period (`count` steps: durations d, rates r row by row) from the current state
 * until the state after period p equals the one after p - 1 up to a translation (`tol`), or
 * `max_periods`; measure the last period. The one periodic loop: `periodic` and
 * `periodic_batch` both run it. */
static int run_periods(Solver *self, const double *d, const double *r, Py_ssize_t count,
                       long long max_periods, double tol, PeriodicOut *out)
{
    long long p = 0, periodic_at = -1, events0 = 0;
    double dissipated0 = 0.0, displacement = 0.0;
    int n = self->m.n, n1 = self->m.n1, rc = 0;
    while (rc == 0 && p < max_periods) {
        mark(self);
        events0 = self->st.event_count;
        dissipated0 = self->st.dissipated;
        for (Py_ssize_t i = 0; i < count && rc == 0; i++)
            rc = advance(self, r + (size_t)i * (size_t)n, d[i]);
        if (rc < 0 || (rc = PyErr_CheckSignals()) < 0)
            return -1;
        p++;
        if (repeats_mark(self, tol)) {
            periodic_at = p;
            break;
        }
    }
    for (int j = 0; j < n1; j++)
        displacement += self->st.legs[j] - self->mark_legs[j];
    out->periods = p;
    out->periodic_at = periodic_at;
    out->displacement = displacement / n1;
    out->events = self->st.event_count - events0;
    out->dissipated = self->st.dissipated - dissipated0;
    return 0;
}

static int check_durations(const double *d, Py_ssize_t count)
{
    for (Py_ssize_t i = 0; i < count; i++)
        if (!(d[i] >= 0.0) || !isfinite(d[i])) {
            PyErr_SetString(PyExc_ValueError, "durations: must be finite and >= 0");
            return -1;
        }
    return 0;
}

/* periodic(durations, rates, max_periods, tol=1e-12)
 *   -> (periods_run, periodic_at or None, displacement, events, dissipated)
 * Plays the period (flat columns) until the state after period p equals the one after p - 1
 * up to a translation, or max_periods; the last three are measured over the last period. */
static PyObject *Solver_periodic(Solver *self, PyObject *args)
{
    PyObject *dur_o, *rates_o;
    long long max_periods;
    double tol = 1e-12;
    if (!idle(self) || !PyArg_ParseTuple(args, "OOL|d", &dur_o, &rates_o, &max_periods, &tol))
        return NULL;
    if (max_periods < 1) {
        PyErr_SetString(PyExc_ValueError, "max_periods: must be >= 1");
        return NULL;
    }
    Py_buffer dur, rates;
    if (get_buffer(dur_o, &dur, -1, 'd', "durations") < 0)
        return NULL;
    Py_ssize_t count = dur.len / 8;
    if (get_buffer(rates_o, &rates, count * self->m.n, 'd', "rates") < 0) {
        PyBuffer_Release(&dur);
        return NULL;
    }
    PeriodicOut out;
    int rc = check_durations(dur.buf, count);
    if (rc == 0)
        rc = run_periods(self, dur.buf, rates.buf, count, max_periods, tol, &out);
    PyBuffer_Release(&dur);
    PyBuffer_Release(&rates);
    if (rc < 0)
        return NULL;
    PyObject *at = out.periodic_at < 0 ? Py_None : PyLong_FromLongLong(out.periodic_at);
    if (at == NULL)
        return NULL;
    if (at == Py_None)
        Py_INCREF(at);
    return Py_BuildValue("LNdLd", out.periods, at, out.displacement, out.events,
                         out.dissipated);
}

enum { BATCH_IN = 8, BATCH_OUT = 2 };

/* periodic_batch(stiffness, rest_length, friction_forward, friction_backward, durations,
 *                rates, steps, per_point_period, max_periods, tol, snap, domain_tol, tie,
 *                max_contacts_per_leg, eps0, legs0, out_float, out_int) -> None
 * M crawlers of this solver's N, one after the other on this solver (its model and state are
 * overwritten): stiffness, rest_length float64[M * N]; frictions float64[M * (N + 1)];
 * durations float64[steps] and rates float64[steps * N], or per point (per_point_period)
 * float64[M * steps] and [M * steps * N]; eps0 float64[M * N] and legs0 float64[M * (N + 1)]
 * or None (zeros; the reference positions). Per point, as `run_periodic` does it: the model
 * (snap tolerance snap * the largest friction bound), the initial tension, its check against
 * K (domain_tol * the largest bound) and its faces, then `run_periods`. Out, per point i:
 * out_float[3 * M] = displacement, dissipated, stroke (rows of M); out_int[5 * M] = periods
 * run, periodic_at (-1 never), events, unique, status (0, or 1 + the first leg whose
 * friction bound the initial tension breaks: that point is not run). */
static PyObject *Solver_periodic_batch(Solver *self, PyObject *args)
{
    PyObject *in_o[BATCH_IN], *eps_o, *legs_o, *out_o[BATCH_OUT];
    Py_ssize_t steps;
    int per_point;
    long long max_periods;
    double tol, snap_f, domain_f, tie;
    long per_leg;
    if (!idle(self) ||
        !PyArg_ParseTuple(args, "OOOOOOnpLddddlOOOO", &in_o[0], &in_o[1], &in_o[2], &in_o[3],
                          &in_o[4], &in_o[5], &steps, &per_point, &max_periods, &tol, &snap_f,
                          &domain_f, &tie, &per_leg, &eps_o, &legs_o, &out_o[0], &out_o[1]))
        return NULL;
    if (max_periods < 1 || steps < 1 || per_leg < 1 || per_leg > 1000) {
        PyErr_SetString(PyExc_ValueError,
                        "periodic_batch: max_periods >= 1, steps >= 1, 1 to 1000 contacts");
        return NULL;
    }
    Model *m = &self->m;
    State *st = &self->st;
    int n = m->n, n1 = m->n1;
    Py_buffer view[BATCH_IN + BATCH_OUT];
    int held = 0, rc = 0;
    if (get_buffer(in_o[0], &view[0], -1, 'd', "stiffness") < 0)
        return NULL;
    held = 1;
    Py_ssize_t count = view[0].len / 8 / n;
    Py_ssize_t size[BATCH_IN] = {
        count * n, count * n, count * n1, count * n1, (per_point ? count : 1) * steps,
        (per_point ? count : 1) * steps * n, count * n, count * n1};
    const char *names[BATCH_IN] = {"stiffness", "rest_length", "friction_forward",
                                   "friction_backward", "durations", "rates", "eps0", "legs0"};
    PyObject *objs[BATCH_IN] = {in_o[0], in_o[1], in_o[2], in_o[3], in_o[4], in_o[5], eps_o,
                                legs_o};
    const double *in[BATCH_IN] = {NULL};
    if (view[0].len != count * n * 8) {
        PyErr_SetString(PyExc_ValueError, "stiffness: expected M * N float64 values");
        rc = -1;
    }
    in[0] = view[0].buf;
    for (int b = 1; rc == 0 && b < BATCH_IN; b++) {
        if (objs[b] == Py_None && b >= 6) {
            view[held++].obj = NULL;
            continue;
        }
        if (get_buffer(objs[b], &view[held], size[b], 'd', names[b]) < 0) {
            rc = -1;
            break;
        }
        in[b] = view[held++].buf;
    }
    double *outf = NULL;
    int64_t *outi = NULL;
    if (rc == 0 && get_buffer_as(out_o[0], &view[held], 3 * count, 'd', "out_float",
                                 PyBUF_WRITABLE) < 0)
        rc = -1;
    if (rc == 0) {
        outf = view[held++].buf;
        if (get_buffer_as(out_o[1], &view[held], 5 * count, 'q', "out_int",
                          PyBUF_WRITABLE) < 0)
            rc = -1;
        else
            outi = view[held++].buf;
    }
    if (rc == 0)
        rc = check_durations(in[4], size[4]);
    int record = self->record;
    self->record = 0;
    for (Py_ssize_t i = 0; rc == 0 && i < count; i++) {
        const double *k = in[0] + i * n, *len = in[1] + i * n;
        const double *fp = in[2] + i * n1, *fm = in[3] + i * n1;
        const double *d = in[4] + (per_point ? i * steps : 0);
        const double *r = in[5] + (per_point ? i * steps * n : 0);
        double force = 0.0;
        for (int j = 0; j < n1; j++)
            force = fmax(force, fmax(fp[j], fm[j]));
        for (int c = 0; c < n; c++) {
            m->k[c] = k[c];
            m->len[c] = len[c];
            m->a[c] = k[c] / len[c]; /* CrawlerParams.spring */
        }
        memcpy(m->fp, fp, sizeof(double) * n1);
        memcpy(m->fm, fm, sizeof(double) * n1);
        derive_model(m, snap_f * force, tie, per_leg);
        /* the initial state: eps0 (zeros), legs0 (X_1 = 0, X_{j+1} = X_j + L_j), tension */
        st->legs[0] = in[7] ? in[7][i * n1] : 0.0;
        for (int c = 0; c < n; c++) {
            st->eps[c] = in[6] ? in[6][i * n + c] : 0.0;
            st->legs[c + 1] = in[7] ? in[7][i * n1 + c + 1] : st->legs[c] + len[c];
        }
        for (int c = 0; c < n; c++) /* CrawlerParams.tension */
            st->tension[c] = m->a[c] * ((st->legs[c + 1] - st->legs[c]) - len[c] -
                                        len[c] * st->eps[c]);
        double stroke = 0.0;
        for (Py_ssize_t s = 0; s < steps; s++)
            for (int c = 0; c < n; c++)
                stroke += fabs(r[s * n + c]) * d[s];
        int bad = outside(m, st->tension, domain_f * force);
        PeriodicOut out = {0, -1, 0, 0.0, 0.0};
        if (bad < 0) {
            memset(st->active, 0, sizeof(int) * (size_t)n1);
            mark_faces(m, st->active, st->tension, domain_f * force);
            fresh_start(self);
            rc = run_periods(self, d, r, steps, max_periods, tol, &out);
        }
        outf[i] = out.displacement;
        outf[count + i] = out.dissipated;
        outf[2 * count + i] = stroke;
        outi[i] = out.periods;
        outi[count + i] = out.periodic_at;
        outi[2 * count + i] = out.events;
        outi[3 * count + i] = bad < 0 ? st->unique : 1;
        outi[4 * count + i] = bad + 1;
    }
    self->record = record;
    for (int b = 0; b < held; b++)
        if (view[b].obj != NULL)
            PyBuffer_Release(&view[b]);
    if (rc < 0)
        return NULL;
    Py_RETURN_NONE;
}

/* project(active, epsdot) -> (udot, tdot, w, active_after, unique, dissipation) */
static PyObject *Solver_project(Solver *self, PyObject *args)
{
    PyObject *active_o, *rate_o;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO", &active_o, &rate_o))
        return NULL;
    int *active = self->slip; /* scratch */
    if (read_ints(active_o, active, self->m.n1, "active") < 0 ||
        read_vector(rate_o, self->rate, self->m.n, "epsdot") < 0)
        return NULL;
    if (project(&self->m, &self->s, active, self->rate, &self->mo) < 0)
        return NULL;
    int n = self->m.n, n1 = self->m.n1;
    return Py_BuildValue("NNNNOd", float_tuple(self->mo.udot, n1),
                         float_tuple(self->mo.tdot, n), float_tuple(self->mo.w, n1),
                         member_tuple(bound_members, self->mo.active, n1),
                         self->mo.unique ? Py_True : Py_False, self->mo.dissipation);
}

/* events() -> (time float64, leg int32, before int8, after int8) as bytes columns */
static PyObject *Solver_events(Solver *self, PyObject *noargs)
{
    (void)noargs;
    EventColumns *ev = &self->ev;
    Py_ssize_t k = ev->len;
    if (k == 0) /* the columns may not be allocated yet (NULL would give None) */
        return Py_BuildValue("y#y#y#y#", "", (Py_ssize_t)0, "", (Py_ssize_t)0, "",
                             (Py_ssize_t)0, "", (Py_ssize_t)0);
    return Py_BuildValue("y#y#y#y#", (const char *)ev->time, k * 8, (const char *)ev->leg,
                         k * 4, (const char *)ev->before, k, (const char *)ev->after, k);
}

static PyObject *Solver_clear_events(Solver *self, PyObject *noargs)
{
    (void)noargs;
    self->ev.len = 0;
    Py_RETURN_NONE;
}

/* event(i) -> (time, leg, before, after), before/after as Slip members */
static PyObject *Solver_event(Solver *self, PyObject *arg)
{
    Py_ssize_t i = PyLong_AsSsize_t(arg);
    if (i == -1 && PyErr_Occurred())
        return NULL;
    if (i < 0)
        i += self->ev.len;
    if (i < 0 || i >= self->ev.len) {
        PyErr_SetString(PyExc_IndexError, "event index out of range");
        return NULL;
    }
    int ba[2] = {self->ev.before[i], self->ev.after[i]};
    PyObject *members = member_tuple(slip_members, ba, 2);
    if (members == NULL)
        return NULL;
    PyObject *out = Py_BuildValue("diOO", self->ev.time[i], (int)self->ev.leg[i],
                                  PyTuple_GET_ITEM(members, 0), PyTuple_GET_ITEM(members, 1));
    Py_DECREF(members);
    return out;
}

#define GETTER(name, expr)                                                  \
    static PyObject *get_##name(Solver *self, void *closure)                \
    {                                                                       \
        (void)closure;                                                      \
        if (!ready(self))                                                   \
            return NULL;                                                    \
        return expr;                                                        \
    }

GETTER(eps, float_list(self->st.eps, self->m.n))
GETTER(legs, float_list(self->st.legs, self->m.n1))
GETTER(tension, float_list(self->st.tension, self->m.n))
GETTER(velocity, float_tuple(self->st.velocity, self->m.n1))
GETTER(eps_rate, float_tuple(self->st.eps_rate, self->m.n))
GETTER(active, member_tuple(bound_members, self->st.active, self->m.n1))
GETTER(slip, member_tuple(slip_members, self->st.slip, self->m.n1))
GETTER(time, PyFloat_FromDouble(self->st.time))
GETTER(work, PyFloat_FromDouble(self->st.work))
GETTER(dissipated, PyFloat_FromDouble(self->st.dissipated))
GETTER(event_count, PyLong_FromLongLong(self->st.event_count))
GETTER(event_len, PyLong_FromSsize_t(self->ev.len))
GETTER(unique_now, PyBool_FromLong(self->st.unique_now))
GETTER(unique, PyBool_FromLong(self->st.unique))
GETTER(record, PyBool_FromLong(self->record))
GETTER(segments, PyLong_FromLong(self->m.n))

static int set_record(Solver *self, PyObject *value, void *closure)
{
    (void)closure;
    int v = value == NULL ? -1 : PyObject_IsTrue(value);
    if (v < 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_TypeError, "record: cannot delete");
        return -1;
    }
    self->record = v;
    return 0;
}

static PyGetSetDef Solver_getset[] = {
    {"eps", (getter)get_eps, NULL, "eps_i (list)", NULL},
    {"legs", (getter)get_legs, NULL, "absolute leg positions (list)", NULL},
    {"tension", (getter)get_tension, NULL, "T_i (list)", NULL},
    {"velocity", (getter)get_velocity, NULL, "leg velocities of the last stretch", NULL},
    {"eps_rate", (getter)get_eps_rate, NULL, "the rate last applied", NULL},
    {"active", (getter)get_active, NULL, "per leg, the face of K it sits on", NULL},
    {"slip", (getter)get_slip, NULL, "per leg, its slip in the last stretch", NULL},
    {"time", (getter)get_time, NULL, NULL, NULL},
    {"work", (getter)get_work, NULL, "actuator work", NULL},
    {"dissipated", (getter)get_dissipated, NULL, NULL, NULL},
    {"event_count", (getter)get_event_count, NULL, "slip events since reset", NULL},
    {"event_len", (getter)get_event_len, NULL, "recorded events held", NULL},
    {"unique_now", (getter)get_unique_now, NULL, NULL, NULL},
    {"unique", (getter)get_unique, NULL, NULL, NULL},
    {"record", (getter)get_record, (setter)set_record, "record events as columns", NULL},
    {"segments", (getter)get_segments, NULL, NULL, NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyMethodDef Solver_methods[] = {
    {"set_model", (PyCFunction)Solver_set_model, METH_VARARGS, "New parameters, same N."},
    {"reset", (PyCFunction)Solver_reset, METH_VARARGS, "A fresh state."},
    {"set_tension", (PyCFunction)Solver_set_tension, METH_VARARGS, "Tension and faces."},
    {"advance", (PyCFunction)Solver_advance, METH_VARARGS, "Hold a rate, exactly."},
    {"run_steps", (PyCFunction)Solver_run_steps, METH_VARARGS, "Play a list of steps."},
    {"run_program", (PyCFunction)Solver_run_program, METH_VARARGS, "Play columns/repeats."},
    {"periodic", (PyCFunction)Solver_periodic, METH_VARARGS, "Periods until periodic."},
    {"periodic_batch", (PyCFunction)Solver_periodic_batch, METH_VARARGS,
     "Many crawlers of this N, each run until periodic, into columns."},
    {"project", (PyCFunction)Solver_project, METH_VARARGS, "One projection."},
    {"events", (PyCFunction)Solver_events, METH_NOARGS, "Event columns as bytes."},
    {"event", (PyCFunction)Solver_event, METH_O, "One recorded event."},
    {"clear_events", (PyCFunction)Solver_clear_events, METH_NOARGS, "Drop recorded events."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject SolverType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "crawler_ros.model._kernel.Solver",
    .tp_doc = "The exact solver of one crawler: its model and its state.",
    .tp_basicsize = sizeof(Solver),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Solver_init,
    .tp_dealloc = (destructor)Solver_dealloc,
    .tp_methods = Solver_methods,
    .tp_getset = Solver_getset,
};

/* members(bounds, slips): the enum members for -1, 0, +1 that getters return. */
static PyObject *kernel_members(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *bounds, *slips;
    if (!PyArg_ParseTuple(args, "O!O!", &PyTuple_Type, &bounds, &PyTuple_Type, &slips))
        return NULL;
    if (PyTuple_GET_SIZE(bounds) != 3 || PyTuple_GET_SIZE(slips) != 3) {
        PyErr_SetString(PyExc_ValueError, "members: expected two 3-tuples");
        return NULL;
    }
    Py_INCREF(bounds);
    Py_INCREF(slips);
    Py_XSETREF(bound_members, bounds);
    Py_XSETREF(slip_members, slips);
    Py_RETURN_NONE;
}

static PyMethodDef kernel_methods[] = {
    {"members", kernel_members, METH_VARARGS, "Set the enum members for -1, 0, +1."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel", "The exact solver of the crawler model.", -1,
    kernel_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    str_duration = PyUnicode_InternFromString("duration");
    str_eps_rate = PyUnicode_InternFromString("eps_rate");
    if (str_duration == NULL || str_eps_rate == NULL || PyType_Ready(&SolverType) < 0)
        return NULL;
    PyObject *mod = PyModule_Create(&kernel_module);
    if (mod == NULL)
        return NULL;
    Py_INCREF(&SolverType);
    if (PyModule_AddObject(mod, "Solver", (PyObject *)&SolverType) < 0) {
        Py_DECREF(&SolverType);
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
