/* Slip events (a leg starting, stopping or reversing), counted always, kept as columns when
 * the solver records: time, leg (0-based), slip before and after. Recording one is
 * cr_record_slip() in events.h (inline: it runs at every slip change); growing the columns
 * is here. */
#include <stdlib.h>

#include "solver.h"

cr_status cr_events_grow(cr_events *ev)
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
