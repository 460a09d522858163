/* What the binding's two files share (_kernel.c, _kernel_batch.c). */
#ifndef CRAWLER_KERNEL_BINDING_H
#define CRAWLER_KERNEL_BINDING_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "csrc/solver.h"

/* A status as the Python exception it means (CR_STOPPED: the hook set one already); 0 for
 * CR_OK, -1 otherwise. `m` may be NULL. */
int kernel_raise_status(cr_status rc, const cr_model *m);

/* A C-contiguous buffer of 8-byte items of format `kind` ('d' or 'q'). `ndim` > 0 asks for
 * that many dimensions, each of shape[i] (-1: any); `ndim` == 0 any shape of `count` items
 * (-1: any count). ValueError naming `what` otherwise. */
int kernel_get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t count, char kind,
                      const char *what, int ndim, const Py_ssize_t *shape);

PyObject *kernel_periodic_batch(PyObject *module, PyObject *args, PyObject *kwds);

#endif
