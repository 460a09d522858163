/*
 * The CPython binding of the exact solver (csrc/solver.h): arguments in, results out, status
 * codes turned into Python exceptions. No mathematics here; the algorithm is in csrc/.
 *
 *   Solver         one crawler's model and state (evolution.py's Crawler holds one)
 *   periodic_batch many crawlers of one N, each run until periodic (periodic.py), keyword
 *                  arguments in, named arrays out: in _kernel_batch.c
 *   members        the enum members the getters hand back for -1, 0, +1
 *
 * Typed in _kernel.pyi.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#include "_kernel.h"

static PyObject *str_duration, *str_eps_rate;  /* attribute names of a step */
static PyObject *bound_members, *slip_members; /* (-1, 0, +1) as Python enum members */

int kernel_raise_status(cr_status rc, const cr_model *m)
{
    switch (rc) {
    case CR_OK:
        return 0;
    case CR_STOPPED:
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_RuntimeError, "solver: stopped");
        break;
    case CR_NO_MEMORY:
        PyErr_NoMemory();
        break;
    case CR_LCP_UNSOLVED:
        PyErr_SetString(PyExc_RuntimeError, "sliding LCP unsolved");
        break;
    case CR_TOO_MANY_CONTACTS:
        PyErr_Format(PyExc_RuntimeError, "more than %ld face contacts per leg in one interval",
                     m != NULL ? m->max_contacts_per_leg : 0L);
        break;
    case CR_BAD_DURATION:
        PyErr_SetString(PyExc_ValueError, "durations: must be finite and >= 0");
        break;
    case CR_BAD_STEP_INDEX:
        PyErr_SetString(PyExc_ValueError, "program: step index out of range");
        break;
    case CR_MALFORMED_REPEAT:
        PyErr_SetString(PyExc_ValueError, "program: malformed repeat");
        break;
    case CR_TOO_DEEP:
        PyErr_SetString(PyExc_ValueError, "program: repeats nested too deep");
        break;
    default:
        PyErr_Format(PyExc_ValueError, "solver: invalid argument (status %d)", (int)rc);
    }
    return -1;
}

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

static PyObject *float_sequence(const double *values, Py_ssize_t len, int as_list)
{
    PyObject *t = as_list ? PyList_New(len) : PyTuple_New(len);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < len; i++) {
        PyObject *f = PyFloat_FromDouble(values[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        if (as_list)
            PyList_SET_ITEM(t, i, f);
        else
            PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

static PyObject *float_list(const double *v, Py_ssize_t len) { return float_sequence(v, len, 1); }
static PyObject *float_tuple(const double *v, Py_ssize_t len) { return float_sequence(v, len, 0); }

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

int kernel_get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t count, char kind,
                      const char *what, int ndim, const Py_ssize_t *shape)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    const char *f = view->format ? view->format : "B";
    if (*f == '<' || *f == '=' || *f == '@')
        f++;
    int ok = view->itemsize == 8 && f[1] == '\0' &&
             (kind == 'd' ? f[0] == 'd' : (f[0] == 'q' || f[0] == 'l'));
    ok = ok && (count < 0 || view->len == count * 8);
    if (ok && ndim > 0) {
        ok = view->ndim == ndim;
        for (int i = 0; ok && i < ndim; i++)
            ok = shape[i] < 0 || view->shape[i] == shape[i];
    }
    if (!ok) {
        if (ndim > 0)
            PyErr_Format(PyExc_ValueError, "%s: expected a %d-d array of float64", what, ndim);
        else
            PyErr_Format(PyExc_ValueError, "%s: expected %zd %s values", what, count,
                         kind == 'd' ? "float64" : "int64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* -- the Solver type ------------------------------------------------------------------------ */

typedef struct {
    PyObject_HEAD
    cr_solver sv;
    int ready;
    PyObject *on_segment, *on_progress; /* borrowed while a call runs */
    int busy;                           /* a call that can run Python callbacks is under way */
} Solver;

static int segment_hook(void *ctx, double t0)
{
    Solver *self = ctx;
    PyObject *r = PyObject_CallFunction(self->on_segment, "d", t0);
    Py_XDECREF(r);
    return r == NULL;
}

/* Ctrl-C is honoured (the state left at a step boundary); on_progress(played) if set. */
static int poll_hook(void *ctx, long long played)
{
    Solver *self = ctx;
    if (PyErr_CheckSignals() < 0)
        return 1;
    if (played < 0 || self->on_progress == NULL)
        return 0;
    PyObject *r = PyObject_CallFunction(self->on_progress, "L", played);
    Py_XDECREF(r);
    return r == NULL;
}

/* Callbacks for one call; `busy` refuses state changes from inside them. */
static void begin_call(Solver *self, PyObject *on_segment, PyObject *on_progress)
{
    self->on_segment = (on_segment == NULL || on_segment == Py_None) ? NULL : on_segment;
    self->on_progress = (on_progress == NULL || on_progress == Py_None) ? NULL : on_progress;
    self->sv.hooks.on_segment = self->on_segment ? segment_hook : NULL;
    self->sv.hooks.poll = poll_hook;
    self->sv.hooks.ctx = self;
    self->busy = 1;
}

static void end_call(Solver *self)
{
    self->on_segment = self->on_progress = NULL;
    self->sv.hooks.on_segment = NULL;
    self->busy = 0;
}

static int ready(Solver *self)
{
    if (!self->ready) {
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

static int load_model(cr_solver *sv, PyObject *spring, PyObject *stiffness, PyObject *length,
                      PyObject *fp, PyObject *fm, double snap_tol, double tie, long per_leg)
{
    cr_model *m = &sv->model;
    if (read_vector(spring, m->a, m->n, "spring") < 0 ||
        read_vector(stiffness, m->k, m->n, "stiffness") < 0 ||
        read_vector(length, m->len, m->n, "rest_length") < 0 ||
        read_vector(fp, m->fp, m->n1, "friction_forward") < 0 ||
        read_vector(fm, m->fm, m->n1, "friction_backward") < 0)
        return -1;
    cr_derive_model(m, snap_tol, tie, per_leg);
    return 0;
}

static void Solver_dealloc(Solver *self)
{
    if (self->ready)
        cr_solver_free(&self->sv);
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
    if (self->ready) {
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
    if (cr_solver_new(&self->sv, (int)n) != CR_OK) {
        PyErr_NoMemory();
        return -1;
    }
    self->ready = 1;
    return load_model(&self->sv, spring, stiffness, length, fp, fm, snap_tol, tie, per_leg);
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
    if (load_model(&self->sv, spring, stiffness, length, fp, fm, snap_tol, tie, per_leg) < 0)
        return NULL;
    Py_RETURN_NONE;
}

/* reset(eps, legs, tension, active): a fresh start (time, energy, events cleared). */
static PyObject *Solver_reset(Solver *self, PyObject *args)
{
    PyObject *eps, *legs, *tension, *active;
    if (!idle(self) || !PyArg_ParseTuple(args, "OOOO", &eps, &legs, &tension, &active))
        return NULL;
    cr_state *st = &self->sv.state;
    int n = self->sv.model.n, n1 = self->sv.model.n1;
    if (read_vector(eps, st->eps, n, "eps") < 0 || read_vector(legs, st->legs, n1, "legs") < 0 ||
        read_vector(tension, st->tension, n, "tension") < 0 ||
        read_ints(active, st->active, n1, "active") < 0)
        return NULL;
    cr_fresh_start(&self->sv);
    Py_RETURN_NONE;
}

/* set_tension(tension, active): after new parameters, the same legs and eps. */
static PyObject *Solver_set_tension(Solver *self, PyObject *args)
{
    PyObject *tension, *active;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO", &tension, &active))
        return NULL;
    cr_solver *sv = &self->sv; /* read into scratch: nothing changes unless both read */
    if (read_vector(tension, sv->spare, sv->model.n, "tension") < 0 ||
        read_ints(active, sv->spare_faces, sv->model.n1, "active") < 0)
        return NULL;
    memcpy(sv->state.tension, sv->spare, sizeof(double) * (size_t)sv->model.n);
    memcpy(sv->state.active, sv->spare_faces, sizeof(int) * (size_t)sv->model.n1);
    Py_RETURN_NONE;
}

/* advance(eps_rate, duration, on_segment=None) */
static PyObject *Solver_advance(Solver *self, PyObject *args)
{
    PyObject *rate, *on_segment = Py_None;
    double duration;
    if (!idle(self) || !PyArg_ParseTuple(args, "Od|O", &rate, &duration, &on_segment))
        return NULL;
    if (read_vector(rate, self->sv.rate, self->sv.model.n, "eps_rate") < 0)
        return NULL;
    if (!(duration >= 0.0) || !isfinite(duration)) {
        PyErr_SetString(PyExc_ValueError, "duration: must be finite and >= 0");
        return NULL;
    }
    begin_call(self, on_segment, NULL);
    cr_status rc = cr_advance(&self->sv, self->sv.rate, duration);
    end_call(self);
    if (kernel_raise_status(rc, &self->sv.model) < 0)
        return NULL;
    Py_RETURN_NONE;
}

/* A list or tuple of objects with `duration` and `eps_rate` (a tuple of N floats). */
typedef struct {
    cr_source base;
    PyObject **items;
    Py_ssize_t count, pc;
} list_source;

static cr_status list_next(cr_source *src, int n, double *duration, double *rate, int *have)
{
    list_source *ls = (list_source *)src;
    *have = 0;
    if (ls->pc >= ls->count)
        return CR_OK;
    PyObject *item = ls->items[ls->pc];
    PyObject *d = PyObject_GetAttr(item, str_duration);
    if (d == NULL)
        return CR_STOPPED;
    *duration = PyFloat_AsDouble(d);
    Py_DECREF(d);
    if (*duration == -1.0 && PyErr_Occurred())
        return CR_STOPPED;
    PyObject *r = PyObject_GetAttr(item, str_eps_rate);
    if (r == NULL)
        return CR_STOPPED;
    int length_ok = PyTuple_Check(r) && PyTuple_GET_SIZE(r) == n;
    if (length_ok)
        for (Py_ssize_t i = 0; i < n; i++)
            rate[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(r, i));
    Py_DECREF(r);
    if (PyErr_Occurred())
        return CR_STOPPED;
    if (!length_ok)
        return CR_BAD_LENGTH;
    ls->pc++;
    *have = 1;
    return CR_OK;
}

/* (played, bad_length), or NULL with the exception of `rc`. */
static PyObject *play_result(Solver *self, cr_status rc, long long played)
{
    if (rc == CR_BAD_LENGTH)
        return Py_BuildValue("LO", played, Py_True);
    if (kernel_raise_status(rc, &self->sv.model) < 0)
        return NULL;
    return Py_BuildValue("LO", played, Py_False);
}

/* run_steps(steps, on_progress=None, every=4096, on_segment=None) -> (played, bad_length) */
static PyObject *Solver_run_steps(Solver *self, PyObject *args)
{
    PyObject *steps, *on_progress = Py_None, *on_segment = Py_None;
    long long every = 4096, played = 0;
    if (!idle(self) || !PyArg_ParseTuple(args, "O|OLO", &steps, &on_progress, &every,
                                          &on_segment))
        return NULL;
    if (!PyList_Check(steps) && !PyTuple_Check(steps)) {
        PyErr_SetString(PyExc_TypeError, "steps: expected a list or tuple");
        return NULL;
    }
    /* a private copy of the item pointers: a callback may change the list */
    PyObject *fast = PySequence_Tuple(steps);
    if (fast == NULL)
        return NULL;
    list_source src = {{list_next}, PySequence_Fast_ITEMS(fast), PyTuple_GET_SIZE(fast), 0};
    begin_call(self, on_segment, on_progress);
    cr_status rc = cr_play(&self->sv, &src.base, -1, every, &played);
    end_call(self);
    Py_DECREF(fast);
    return play_result(self, rc, played);
}

/* run_program(durations, rates, ops=None, on_progress=None, every=4096, limit=-1,
 *             on_segment=None) -> (played, False) */
static PyObject *Solver_run_program(Solver *self, PyObject *args)
{
    PyObject *dur_o, *rates_o, *ops_o = Py_None, *on_progress = Py_None,
             *on_segment = Py_None;
    long long every = 4096, limit = -1, played = 0;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO|OOLLO", &dur_o, &rates_o, &ops_o,
                                          &on_progress, &every, &limit, &on_segment))
        return NULL;
    Py_buffer dur, rates, ops = {0};
    if (kernel_get_buffer(dur_o, &dur, -1, 'd', "durations", 0, NULL) < 0)
        return NULL;
    Py_ssize_t m = dur.len / 8;
    if (kernel_get_buffer(rates_o, &rates, m * self->sv.model.n, 'd', "rates", 0, NULL) < 0) {
        PyBuffer_Release(&dur);
        return NULL;
    }
    if (ops_o != Py_None && kernel_get_buffer(ops_o, &ops, -1, 'q', "ops", 0, NULL) < 0) {
        PyBuffer_Release(&dur);
        PyBuffer_Release(&rates);
        return NULL;
    }
    cr_program prog;
    cr_status rc = cr_program_init(&prog, dur.buf, rates.buf, (size_t)m, ops.buf,
                                   (size_t)(ops.len / 8));
    if (rc == CR_OK) {
        begin_call(self, on_segment, on_progress);
        rc = cr_play(&self->sv, &prog.base, limit, every, &played);
        end_call(self);
    }
    cr_program_free(&prog);
    PyBuffer_Release(&dur);
    PyBuffer_Release(&rates);
    if (ops.obj != NULL)
        PyBuffer_Release(&ops);
    return play_result(self, rc, played);
}

/* The results of one periodic run as a dict (names of periodic.COLUMNS). */
static PyObject *periodic_dict(const cr_periodic_out *o, int unique)
{
    return Py_BuildValue("{s:d,s:O,s:L,s:L,s:d,s:d,s:d,s:O,s:O,s:L}",
                         "displacement_per_period", o->displacement, "periodic",
                         o->periodic ? Py_True : Py_False, "periods_to_periodic",
                         o->periods_to_periodic, "events_per_period", o->events,
                         "dissipated_per_period", o->dissipated, "stroke_per_period",
                         o->stroke, "contraction",
                         o->contraction, "orbit_exact", o->orbit_exact ? Py_True : Py_False,
                         "unique", unique ? Py_True : Py_False, "periods_run", o->periods_run);
}

/* periodic(durations, rates, max_periods, tol=1e-12, exact=True) -> dict: the period (flat
 * columns) played from the current state until periodic (periodic.py). */
static PyObject *Solver_periodic(Solver *self, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"durations", "rates", "max_periods", "tol", "exact", NULL};
    PyObject *dur_o, *rates_o;
    long long max_periods;
    double tol = 1e-12;
    int exact = 1;
    if (!idle(self) || !PyArg_ParseTupleAndKeywords(args, kwds, "OOL|dp", names, &dur_o,
                                                     &rates_o, &max_periods, &tol, &exact))
        return NULL;
    if (max_periods < 1) {
        PyErr_SetString(PyExc_ValueError, "max_periods: must be >= 1");
        return NULL;
    }
    Py_buffer dur, rates;
    if (kernel_get_buffer(dur_o, &dur, -1, 'd', "durations", 0, NULL) < 0)
        return NULL;
    Py_ssize_t count = dur.len / 8;
    if (kernel_get_buffer(rates_o, &rates, count * self->sv.model.n, 'd', "rates", 0, NULL) < 0) {
        PyBuffer_Release(&dur);
        return NULL;
    }
    cr_period period = {dur.buf, rates.buf, (size_t)count, max_periods, tol, exact};
    cr_periodic_out out;
    cr_status rc = cr_check_durations(dur.buf, (size_t)count);
    if (rc == CR_OK) {
        begin_call(self, NULL, NULL);
        rc = cr_run_periods(&self->sv, &period, &out);
        end_call(self);
    }
    PyBuffer_Release(&dur);
    PyBuffer_Release(&rates);
    if (kernel_raise_status(rc, &self->sv.model) < 0)
        return NULL;
    return periodic_dict(&out, self->sv.state.unique);
}

/* project(active, epsdot) -> (udot, tdot, w, active_after, unique, dissipation) */
static PyObject *Solver_project(Solver *self, PyObject *args)
{
    PyObject *active_o, *rate_o;
    if (!idle(self) || !PyArg_ParseTuple(args, "OO", &active_o, &rate_o))
        return NULL;
    cr_solver *sv = &self->sv;
    int n = sv->model.n, n1 = sv->model.n1;
    if (read_ints(active_o, sv->spare_faces, n1, "active") < 0 ||
        read_vector(rate_o, sv->rate, n, "epsdot") < 0)
        return NULL;
    cr_motion *mo = &sv->motion;
    if (kernel_raise_status(cr_project(&sv->model, &sv->scratch, sv->spare_faces, sv->rate, mo),
                     &sv->model) < 0)
        return NULL;
    return Py_BuildValue("NNNNOd", float_tuple(mo->udot, n1), float_tuple(mo->tdot, n),
                         float_tuple(mo->w, n1), member_tuple(bound_members, mo->active, n1),
                         mo->unique ? Py_True : Py_False, mo->dissipation);
}

/* events() -> (time float64, leg int32, before int8, after int8) as bytes columns */
static PyObject *Solver_events(Solver *self, PyObject *noargs)
{
    (void)noargs;
    cr_events *ev = &self->sv.events;
    Py_ssize_t k = (Py_ssize_t)ev->len;
    if (k == 0) /* the columns may not be allocated yet (NULL would give None) */
        return Py_BuildValue("y#y#y#y#", "", (Py_ssize_t)0, "", (Py_ssize_t)0, "",
                             (Py_ssize_t)0, "", (Py_ssize_t)0);
    return Py_BuildValue("y#y#y#y#", (const char *)ev->time, k * 8, (const char *)ev->leg,
                         k * 4, (const char *)ev->before, k, (const char *)ev->after, k);
}

static PyObject *Solver_clear_events(Solver *self, PyObject *noargs)
{
    (void)noargs;
    self->sv.events.len = 0;
    Py_RETURN_NONE;
}

/* event(i) -> (time, leg, before, after), before/after as Slip members */
static PyObject *Solver_event(Solver *self, PyObject *arg)
{
    cr_events *ev = &self->sv.events;
    Py_ssize_t i = PyLong_AsSsize_t(arg), len = (Py_ssize_t)ev->len;
    if (i == -1 && PyErr_Occurred())
        return NULL;
    if (i < 0)
        i += len;
    if (i < 0 || i >= len) {
        PyErr_SetString(PyExc_IndexError, "event index out of range");
        return NULL;
    }
    int ba[2] = {ev->before[i], ev->after[i]};
    PyObject *members = member_tuple(slip_members, ba, 2);
    if (members == NULL)
        return NULL;
    PyObject *out = Py_BuildValue("diOO", ev->time[i], (int)ev->leg[i],
                                  PyTuple_GET_ITEM(members, 0), PyTuple_GET_ITEM(members, 1));
    Py_DECREF(members);
    return out;
}

#define GETTER(name, expr)                                                                    \
    static PyObject *get_##name(Solver *self, void *closure)                                  \
    {                                                                                         \
        (void)closure;                                                                        \
        if (!ready(self))                                                                     \
            return NULL;                                                                      \
        const cr_state *st = &self->sv.state;                                                 \
        int n = self->sv.model.n, n1 = self->sv.model.n1;                                     \
        (void)st, (void)n, (void)n1;                                                          \
        return expr;                                                                          \
    }

GETTER(eps, float_list(st->eps, n))
GETTER(legs, float_list(st->legs, n1))
GETTER(tension, float_list(st->tension, n))
GETTER(velocity, float_tuple(st->velocity, n1))
GETTER(eps_rate, float_tuple(st->eps_rate, n))
GETTER(active, member_tuple(bound_members, st->active, n1))
GETTER(slip, member_tuple(slip_members, st->slip, n1))
GETTER(time, PyFloat_FromDouble(st->time))
GETTER(work, PyFloat_FromDouble(st->work))
GETTER(dissipated, PyFloat_FromDouble(st->dissipated))
GETTER(event_count, PyLong_FromLongLong(st->event_count))
GETTER(event_len, PyLong_FromSize_t(self->sv.events.len))
GETTER(unique_now, PyBool_FromLong(st->unique_now))
GETTER(unique, PyBool_FromLong(st->unique))
GETTER(record, PyBool_FromLong(self->sv.record))
GETTER(segments, PyLong_FromLong(n))

static int set_record(Solver *self, PyObject *value, void *closure)
{
    (void)closure;
    int v = value == NULL ? -1 : PyObject_IsTrue(value);
    if (v < 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_TypeError, "record: cannot delete");
        return -1;
    }
    self->sv.record = v;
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
    {"periodic", (PyCFunction)(void (*)(void))Solver_periodic, METH_VARARGS | METH_KEYWORDS,
     "Periods until periodic: the limit cycle."},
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
    {"periodic_batch", (PyCFunction)(void (*)(void))kernel_periodic_batch,
     METH_VARARGS | METH_KEYWORDS, "Many crawlers of one N, each run until periodic."},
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
