/* The solver's memory, laid out from CR_SOLVER_ARRAYS, and its derived model. */
#include <stdlib.h>
#include <string.h>

#include "solver.h"

cr_status cr_solver_new(cr_solver *sv, int segments)
{
    memset(sv, 0, sizeof(*sv));
    if (segments < 1)
        return CR_BAD_ARGUMENT;
    int n = segments, n1 = segments + 1;
    size_t bytes = 0;
#define CR_SIZE(type, member, count) bytes += CR_ARRAY_BYTES(type, count);
    CR_SOLVER_ARRAYS(CR_SIZE)
#undef CR_SIZE
    char *block = calloc(1, bytes);
    if (block == NULL)
        return CR_NO_MEMORY;
    size_t offset = 0;
#define CR_PLACE(type, member, count)                                                         \
    sv->member = (type *)(void *)(block + offset);                                            \
    offset += CR_ARRAY_BYTES(type, count);
    CR_SOLVER_ARRAYS(CR_PLACE)
#undef CR_PLACE
    sv->block = block;
    sv->model.n = n;
    sv->model.n1 = n1;
    sv->record = 1;
    sv->state.unique_now = sv->state.unique = 1;
    return CR_OK;
}

void cr_solver_free(cr_solver *sv)
{
    cr_periodic_free(sv);
    cr_events_free(&sv->events);
    free(sv->block);
    sv->block = NULL;
}

void cr_derive_model(cr_model *m, double snap_tol, double tie, long max_contacts_per_leg)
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
    m->max_contacts_per_leg = max_contacts_per_leg;
    m->max_contacts = max_contacts_per_leg * n1 + 2;
}

void cr_fresh_start(cr_solver *sv)
{
    cr_state *st = &sv->state;
    st->time = st->work = st->dissipated = 0.0;
    st->event_count = 0;
    st->unique_now = st->unique = 1;
    for (int j = 0; j < sv->model.n1; j++) {
        st->slip[j] = 0;
        st->velocity[j] = 0.0;
    }
    for (int i = 0; i < sv->model.n; i++)
        st->eps_rate[i] = 0.0;
    sv->events.len = 0;
}
