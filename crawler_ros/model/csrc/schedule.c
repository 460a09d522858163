/* Schedules: where the next step comes from, and playing them. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "solver.h"

cr_status cr_check_durations(const double *d, size_t count)
{
    for (size_t i = 0; i < count; i++)
        if (!(d[i] >= 0.0) || !isfinite(d[i]))
            return CR_BAD_DURATION;
    return CR_OK;
}

/* Close the repeats that end at pc; 1 if the program goes on, 0 at its end. */
static int close_repeats(cr_program *p)
{
    while (p->depth > 0 && p->pc == (size_t)p->frames[3 * p->depth - 2]) {
        int64_t *f = p->frames + 3 * (p->depth - 1);
        if (--f[2] > 0)
            p->pc = (size_t)f[0];
        else
            p->depth--;
    }
    return p->pc < p->nops;
}

/* Open the repeat at pc (ops -1, count, length), or skip it when it plays nothing. */
static cr_status open_repeat(cr_program *p)
{
    const int64_t *ops = p->ops;
    size_t pc = p->pc;
    int64_t limit = p->depth ? p->frames[3 * p->depth - 2] : (int64_t)p->nops;
    if (ops[pc] != -1 || pc + 2 >= p->nops || ops[pc + 1] < 0 || ops[pc + 2] < 0 ||
        ops[pc + 2] > limit - (int64_t)(pc + 3))
        return CR_MALFORMED_REPEAT;
    int64_t start = (int64_t)pc + 3, end = start + ops[pc + 2], times = ops[pc + 1];
    if (times == 0 || end == start) {
        p->pc = (size_t)end;
        return CR_OK;
    }
    if (p->depth == p->max_depth)
        return CR_TOO_DEEP;
    int64_t *f = p->frames + 3 * p->depth++;
    f[0] = start;
    f[1] = end;
    f[2] = times;
    p->pc = (size_t)start;
    return CR_OK;
}

static cr_status program_next(cr_source *src, int n, double *duration, double *rate,
                              int *have)
{
    cr_program *p = (cr_program *)src;
    size_t index;
    *have = 0;
    if (p->ops == NULL) {
        if (p->pc >= p->count)
            return CR_OK;
        index = p->pc++;
    } else {
        for (;;) {
            if (!close_repeats(p))
                return CR_OK;
            int64_t op = p->ops[p->pc];
            if (op >= 0) {
                if ((uint64_t)op >= p->count)
                    return CR_BAD_STEP_INDEX;
                p->pc++;
                index = (size_t)op;
                break;
            }
            cr_status rc = open_repeat(p);
            if (rc != CR_OK)
                return rc;
        }
    }
    *duration = p->durations[index];
    memcpy(rate, p->rates + index * (size_t)n, sizeof(double) * (size_t)n);
    *have = 1;
    return CR_OK;
}

cr_status cr_program_init(cr_program *p, const double *durations, const double *rates,
                          size_t count, const int64_t *ops, size_t nops)
{
    memset(p, 0, sizeof(*p));
    p->base.next = program_next;
    p->durations = durations;
    p->rates = rates;
    p->count = count;
    if (ops != NULL) {
        p->ops = ops;
        p->nops = nops;
        p->max_depth = nops / 3 + 1;
        p->frames = malloc(sizeof(int64_t) * 3 * p->max_depth);
        if (p->frames == NULL)
            return CR_NO_MEMORY;
    }
    return cr_check_durations(durations, count);
}

void cr_program_free(cr_program *p)
{
    free(p->frames);
    p->frames = NULL;
}

cr_status cr_play(cr_solver *sv, cr_source *src, long long limit, long long every,
                  long long *played)
{
    double duration;
    int have;
    if (every < 1)
        every = 1;
    for (;;) {
        if (limit >= 0 && *played >= limit)
            return CR_OK;
        /* a program's steps by a direct call (inlined here), any other source's by its own */
        cr_status rc = src->next == program_next
                           ? program_next(src, sv->model.n, &duration, sv->rate, &have)
                           : src->next(src, sv->model.n, &duration, sv->rate, &have);
        if (rc != CR_OK || !have)
            return rc;
        if ((rc = cr_advance(sv, sv->rate, duration)) != CR_OK)
            return rc;
        ++*played;
        if (*played % every == 0 && sv->hooks.poll != NULL &&
            sv->hooks.poll(sv->hooks.ctx, *played))
            return CR_STOPPED;
    }
}
