/* Slip events (a leg starting, stopping or reversing), counted always, kept as columns when
 * the solver records: time, leg (0-based), slip before and after. */
#include <stdlib.h>

#include "solver.h"

static cr_status grow(cr_events *ev)
{
    size_t cap = ev->cap ? 2 * ev->cap : 1024;
    double *t = realloc(ev->time, cap * sizeof(double));
    if (t == NULL)
        return CR_NO_MEMORY;
    ev->time = t;
    int32_t *l = realloc(ev->leg, cap * sizeof(int32_t));
    if (l == NULL)
        return CR_NO_MEMORY;
    ev->leg = l;
    int8_t *b = realloc(ev->before, cap);
    if (b == NULL)
        return CR_NO_MEMORY;
    ev->before = b;
    int8_t *a = realloc(ev->after, cap);
    if (a == NULL)
        return CR_NO_MEMORY;
    ev->after = a;
    ev->cap = cap;
    return CR_OK;
}

void cr_events_free(cr_events *ev)
{
    free(ev->time);
    free(ev->leg);
    free(ev->before);
    free(ev->after);
    ev->time = NULL;
    ev->leg = NULL;
    ev->before = ev->after = NULL;
    ev->len = ev->cap = 0;
}

/* The legs whose slip differs from the state's are events at the state's time. */
cr_status cr_record_slip(cr_solver *sv, const int *slip)
{
    cr_state *st = &sv->state;
    cr_events *ev = &sv->events;
    for (int j = 0; j < sv->model.n1; j++) {
        if (slip[j] == st->slip[j])
            continue;
        st->event_count++;
        if (sv->record) {
            if (ev->len == ev->cap && grow(ev) != CR_OK)
                return CR_NO_MEMORY;
            ev->time[ev->len] = st->time;
            ev->leg[ev->len] = j;
            ev->before[ev->len] = (int8_t)st->slip[j];
            ev->after[ev->len] = (int8_t)slip[j];
            ev->len++;
        }
        st->slip[j] = slip[j];
    }
    return CR_OK;
}
