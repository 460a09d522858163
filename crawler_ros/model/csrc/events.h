/* Recording slip events: inline, as it runs at every change of a leg's slip (events.c grows
 * the columns). */
#ifndef CRAWLER_EVENTS_H
#define CRAWLER_EVENTS_H

#include "solver.h"

/* The legs whose slip differs from the state's are events at the state's time. */
static inline cr_status cr_record_slip(cr_solver *sv, const int *slip)
{
    cr_state *st = &sv->state;
    cr_events *ev = &sv->events;
    for (int j = 0; j < sv->model.n1; j++) {
        if (slip[j] == st->slip[j])
            continue;
        st->event_count++;
        if (sv->record) {
            if (ev->len == ev->cap && cr_events_grow(ev) != CR_OK)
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

#endif
