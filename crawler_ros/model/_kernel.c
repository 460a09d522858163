/*
 * Compiled kernel of the exact solver: the same algorithm as projection.py (the LCP on the
 * active faces, Murty's least-index pivoting, Thomas solves, the least-squares rule) and
 * evolution.py (face-to-face walk, ties, position snap, slip events, energy), written
 * operation for operation in the same order so that both give the same numbers.
 * The Python modules are the reference; this file only makes batches of intervals fast.
 *
 * run(model, eps, legs, tension, time, work, dissipated, event_count, unique_now, unique,
 *     active, slip, velocity, steps, events)
 *   model      (spring, stiffness, rest_length, f_forward, f_backward, lower, upper,
 *               snap_tol, tie, max_contacts, bounds, slips, event_type)
 *   eps, legs, tension   lists of floats, updated in place
 *   active, slip         tuples of Bound / Slip members; velocity a tuple of floats
 *   steps      a list or tuple of objects with `duration` (float) and `eps_rate` (N floats);
 *              play stops before the first whose eps_rate has another length
 *   events     a list to append Event objects to, or None
 * returns (steps played, time, work, dissipated, event_count, unique_now, unique, active,
 *          slip, velocity)
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static PyObject *str_duration, *str_eps_rate; /* attribute names of a step */

typedef struct {
    int n;   /* segments */
    int n1;  /* legs */
    double *a, *k, *len, *fp, *fm, *lower, *upper, *diag;
    double snap_tol, tie, stiffest; /* stiffest: max(diag), see projection.py */
    long max_contacts;
    PyObject *bounds;  /* (BACKWARD, NONE, FORWARD), indexed by value + 1 */
    PyObject *slips;
    PyObject *event_type;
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

/* -- parsing ------------------------------------------------------------------------------ */

/* Read `len` numbers of `seq` into `reals` (floats) or, if that is NULL, `ints`. */
static int read_numbers(PyObject *seq, double *reals, int *ints, Py_ssize_t len,
                        const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL)
        return -1;
    int rc = 0;
    if (PySequence_Fast_GET_SIZE(fast) != len) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values", what, len);
        rc = -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; rc == 0 && i < len; i++) {
        if (reals != NULL)
            reals[i] = PyFloat_AsDouble(items[i]);
        else
            ints[i] = (int)PyLong_AsLong(items[i]);
        if (PyErr_Occurred())
            rc = -1;
    }
    Py_DECREF(fast);
    return rc;
}

static int read_vector(PyObject *seq, double *out, Py_ssize_t len, const char *what)
{
    return read_numbers(seq, out, NULL, len, what);
}

static int read_ints(PyObject *seq, int *out, Py_ssize_t len, const char *what)
{
    return read_numbers(seq, NULL, out, len, what);
}

static int write_list(PyObject *list, const double *values, Py_ssize_t len)
{
    for (Py_ssize_t i = 0; i < len; i++) {
        PyObject *f = PyFloat_FromDouble(values[i]);
        if (f == NULL || PyList_SetItem(list, i, f) < 0)
            return -1;
    }
    return 0;
}

static PyObject *member_tuple(PyObject *members, const int *values, int len)
{
    PyObject *t = PyTuple_New(len);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < len; i++) {
        PyObject *m = PyTuple_GET_ITEM(members, values[i] + 1);
        Py_INCREF(m);
        PyTuple_SET_ITEM(t, i, m);
    }
    return t;
}

static PyObject *float_tuple(const double *values, int len)
{
    PyObject *t = PyTuple_New(len);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < len; i++) {
        PyObject *f = PyFloat_FromDouble(values[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* -- projection: the LCP on the active faces --------------------------------------------- */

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
    double vtol = ftol / m->stiffest;
    for (int j = 0; j < n1; j++) {
        s->sliding[j] = 0;
        if (active[j])
            s->on[non++] = j;
    }
    int everything = non == n1;

    if (non == 0) {
        for (int j = 0; j < n1; j++) {
            s->udot[j] = 0.0;
            s->w[j] = q[j];
        }
        found = 1;
    } else if (!everything) {
        long budget = (non < 30) ? (1L << non) + 2 : (1L << 30);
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
         * first, each size in lexicographic order (as itertools.combinations) */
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
    if (!found) {
        PyErr_SetString(PyExc_RuntimeError, "sliding LCP unsolved");
        return -1;
    }

    double *udot = out->udot, *w = out->w;
    memcpy(udot, s->udot, sizeof(double) * n1);
    memcpy(w, s->w, sizeof(double) * n1);
    out->unique = 1;
    if (everything) {
        /* udot + c is admissible for c in [lo, hi]; take the least-squares c */
        double lo = -INFINITY, hi = INFINITY;
        for (int j = 0; j < n1; j++) {
            int b = active[j];
            if ((double)b * w[j] > ftol) {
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

/* -- evolution: the face-to-face walk ----------------------------------------------------- */

typedef struct {
    double time, work, dissipated;
    long long event_count;
    int unique_now, unique;
    double *eps, *legs, *tension, *velocity;
    int *active, *slip;
} State;

static int sign_of(double v) { return (v > 0.0) - (v < 0.0); }

static void snap(const Model *m, int *active, const double *tension)
{
    double prev = 0.0;
    for (int j = 0; j < m->n1; j++) {
        double nxt = (j < m->n) ? tension[j] : 0.0;
        if (!active[j]) {
            double f = prev - nxt;
            if (fabs(f - m->lower[j]) <= m->snap_tol)
                active[j] = 1;
            else if (fabs(f - m->upper[j]) <= m->snap_tol)
                active[j] = -1;
        }
        prev = nxt;
    }
}

static int record_slip(const Model *m, State *st, const int *slip, PyObject *events)
{
    for (int j = 0; j < m->n1; j++) {
        if (slip[j] == st->slip[j])
            continue;
        st->event_count++;
        if (events != Py_None) {
            PyObject *ev = PyObject_CallFunction(
                m->event_type, "diOO", st->time, j, PyTuple_GET_ITEM(m->slips, st->slip[j] + 1),
                PyTuple_GET_ITEM(m->slips, slip[j] + 1));
            if (ev == NULL)
                return -1;
            int rc = PyList_Append(events, ev);
            Py_DECREF(ev);
            if (rc < 0)
                return -1;
        }
        st->slip[j] = slip[j];
    }
    return 0;
}

static int advance(const Model *m, Scratch *s, Motion *mo, State *st, const double *rate,
                   double duration, int *slip, int *hits, int *faces, PyObject *events)
{
    int n = m->n, n1 = m->n1;
    if (duration == 0.0)
        return 0;
    double remaining = duration;
    for (long it = 0; it < m->max_contacts; it++) {
        if (project(m, s, st->active, rate, mo) < 0)
            return -1;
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
            if (dt < 0.0)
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
            if (changed && record_slip(m, st, slip, events) < 0)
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
    PyErr_Format(PyExc_RuntimeError, "more than %ld face contacts in one interval",
                 m->max_contacts);
    return -1;
}

/* -- the Python entry point --------------------------------------------------------------- */

static PyObject *kernel_run(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *model_t, *eps_l, *legs_l, *tension_l, *active_t, *slip_t, *velocity_t;
    PyObject *steps_o, *events;
    double time0, work0, dissipated0;
    long long event_count;
    int unique_now, unique;
    if (!PyArg_ParseTuple(args, "O!O!O!O!dddLppOOOOO", &PyTuple_Type, &model_t,
                          &PyList_Type, &eps_l, &PyList_Type, &legs_l, &PyList_Type,
                          &tension_l, &time0, &work0, &dissipated0, &event_count, &unique_now,
                          &unique, &active_t, &slip_t, &velocity_t, &steps_o, &events))
        return NULL;
    if (!PyList_Check(steps_o) && !PyTuple_Check(steps_o)) {
        PyErr_SetString(PyExc_TypeError, "steps: expected a list or tuple");
        return NULL;
    }
    if (events != Py_None && !PyList_Check(events)) {
        PyErr_SetString(PyExc_TypeError, "events: expected a list or None");
        return NULL;
    }
    if (PyTuple_GET_SIZE(model_t) != 13) {
        PyErr_SetString(PyExc_TypeError, "model: expected a 13-tuple");
        return NULL;
    }
    Model m;
    Py_ssize_t n = PyList_GET_SIZE(eps_l);
    if (n < 1 || n > 100000) {
        PyErr_SetString(PyExc_ValueError, "eps: bad length");
        return NULL;
    }
    m.n = (int)n;
    m.n1 = m.n + 1;
    int n1 = m.n1;
    /* one block for every array: model, scratch, motion, state, the step's rate */
    size_t doubles = (size_t)(8 * n1 + 6 * n1 + 3 * n1 + 4 * n1 + n1);
    size_t ints = (size_t)(4 * n1 + n1 + 2 * n1 + 3 * n1);
    char *block = PyMem_Calloc(1, doubles * sizeof(double) + ints * sizeof(int));
    if (block == NULL)
        return PyErr_NoMemory();
    double *d = (double *)block;
    int *iv = (int *)(d + doubles);
    m.a = d; m.k = d + n1; m.len = d + 2 * n1; m.fp = d + 3 * n1; m.fm = d + 4 * n1;
    m.lower = d + 5 * n1; m.upper = d + 6 * n1; m.diag = d + 7 * n1;
    Scratch s = {d + 8 * n1, d + 9 * n1, d + 10 * n1, d + 11 * n1, d + 12 * n1, d + 13 * n1,
                 iv, iv + n1, iv + 2 * n1, iv + 3 * n1};
    Motion mo = {d + 14 * n1, d + 15 * n1, d + 16 * n1, iv + 4 * n1, 1, 0.0};
    State st = {time0, work0, dissipated0, event_count, unique_now, unique,
                d + 17 * n1, d + 18 * n1, d + 19 * n1, d + 20 * n1, iv + 5 * n1, iv + 6 * n1};
    int *slip = iv + 7 * n1, *hits = iv + 8 * n1, *faces = iv + 9 * n1;
    double *rate = d + 21 * n1;

    int ok = 0;
    Py_ssize_t played = 0;
    PyObject *result = NULL;
    if (read_vector(PyTuple_GET_ITEM(model_t, 0), m.a, n, "spring") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 1), m.k, n, "stiffness") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 2), m.len, n, "rest_length") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 3), m.fp, n1, "friction_forward") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 4), m.fm, n1, "friction_backward") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 5), m.lower, n1, "lower") < 0 ||
        read_vector(PyTuple_GET_ITEM(model_t, 6), m.upper, n1, "upper") < 0)
        goto done;
    m.snap_tol = PyFloat_AsDouble(PyTuple_GET_ITEM(model_t, 7));
    m.tie = PyFloat_AsDouble(PyTuple_GET_ITEM(model_t, 8));
    m.max_contacts = PyLong_AsLong(PyTuple_GET_ITEM(model_t, 9));
    m.bounds = PyTuple_GET_ITEM(model_t, 10);
    m.slips = PyTuple_GET_ITEM(model_t, 11);
    m.event_type = PyTuple_GET_ITEM(model_t, 12);
    if (PyErr_Occurred())
        goto done;
    if (!PyTuple_Check(m.bounds) || PyTuple_GET_SIZE(m.bounds) != 3 ||
        !PyTuple_Check(m.slips) || PyTuple_GET_SIZE(m.slips) != 3) {
        PyErr_SetString(PyExc_TypeError, "model: bounds and slips must be 3-tuples");
        goto done;
    }
    /* diag[j] = a[j-1] + a[j], summed in the order projection.py does */
    m.stiffest = 0.0;
    for (int j = 0; j < n1; j++) {
        m.diag[j] = ((j >= 1) ? m.a[j - 1] : 0.0) + ((j < m.n) ? m.a[j] : 0.0);
        if (m.diag[j] > m.stiffest)
            m.stiffest = m.diag[j];
    }

    if (read_vector(eps_l, st.eps, n, "eps") < 0 ||
        read_vector(legs_l, st.legs, n1, "legs") < 0 ||
        read_vector(tension_l, st.tension, n, "tension") < 0 ||
        read_vector(velocity_t, st.velocity, n1, "velocity") < 0 ||
        read_ints(active_t, st.active, n1, "active") < 0 ||
        read_ints(slip_t, st.slip, n1, "slip") < 0)
        goto done;
    ok = 1;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(steps_o);
    PyObject **items = PySequence_Fast_ITEMS(steps_o);
    for (; played < count; played++) {
        PyObject *duration_o = PyObject_GetAttr(items[played], str_duration);
        if (duration_o == NULL) {
            ok = 0;
            break;
        }
        double duration = PyFloat_AsDouble(duration_o);
        Py_DECREF(duration_o);
        if (duration == -1.0 && PyErr_Occurred()) {
            ok = 0;
            break;
        }
        PyObject *rate_o = PyObject_GetAttr(items[played], str_eps_rate);
        if (rate_o == NULL) {
            ok = 0;
            break;
        }
        int length_ok = PyTuple_Check(rate_o) && PyTuple_GET_SIZE(rate_o) == n;
        if (length_ok) {
            for (Py_ssize_t i = 0; i < n; i++)
                rate[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(rate_o, i));
        }
        Py_DECREF(rate_o);
        if (PyErr_Occurred()) {
            ok = 0;
            break;
        }
        if (!length_ok)
            break; /* the caller says what is wrong with this step */
        if (advance(&m, &s, &mo, &st, rate, duration, slip, hits, faces, events) < 0) {
            ok = 0;
            break;
        }
    }
    /* write the state back, also after an error: the Python solver mutates as it goes */
    {
        PyObject *saved_type, *saved_value, *saved_tb;
        PyErr_Fetch(&saved_type, &saved_value, &saved_tb);
        int wrote = write_list(eps_l, st.eps, n) == 0 && write_list(legs_l, st.legs, n1) == 0 &&
                    write_list(tension_l, st.tension, n) == 0;
        if (saved_type != NULL)
            PyErr_Restore(saved_type, saved_value, saved_tb);
        if (!wrote || !ok)
            goto done;
    }
    {
        PyObject *active_out = member_tuple(m.bounds, st.active, n1);
        PyObject *slip_out = member_tuple(m.slips, st.slip, n1);
        PyObject *velocity_out = float_tuple(st.velocity, n1);
        if (active_out && slip_out && velocity_out)
            result = Py_BuildValue("ndddLOOOOO", played, st.time, st.work, st.dissipated,
                                   st.event_count, st.unique_now ? Py_True : Py_False,
                                   st.unique ? Py_True : Py_False, active_out, slip_out,
                                   velocity_out);
        Py_XDECREF(active_out);
        Py_XDECREF(slip_out);
        Py_XDECREF(velocity_out);
    }
done:
    PyMem_Free(block);
    return result;
}

static PyMethodDef kernel_methods[] = {
    {"run", kernel_run, METH_VARARGS, "Play a batch of constant-rate intervals exactly."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel", "Compiled kernel of the exact crawler solver.", -1,
    kernel_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    str_duration = PyUnicode_InternFromString("duration");
    str_eps_rate = PyUnicode_InternFromString("eps_rate");
    if (str_duration == NULL || str_eps_rate == NULL)
        return NULL;
    return PyModule_Create(&kernel_module);
}
