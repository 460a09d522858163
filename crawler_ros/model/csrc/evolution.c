/*
 * The exact evolution under a constant rate: project, find the first face the tension ray
 * meets (exact division, no time step), move there, repeat. Within one stretch the motion is
 * linear in time, so every number is computed in closed form.
 */
#include <math.h>
#include <string.h>

#include "events.h"
#include "orbit.h"
#include "solver.h"

static int sign_of(double v) { return (v > 0.0) - (v < 0.0); }

/* The time until the first face the tension ray meets, F_j(t) = F_j + t w_j reaching a bound
 * (INFINITY if none); the legs reached within `tie` of it into sv->walk_hits/walk_faces. */
static double first_contact(cr_solver *sv, const cr_motion *mo, int *nhits)
{
    const cr_model *m = &sv->model;
    const double *tension = sv->state.tension;
    int n = m->n, *hits = sv->walk_hits, *faces = sv->walk_faces;
    int count = 0; /* a local: through nhits it could alias hits[] and faces[] */
    double hit_time = INFINITY;
    for (int j = 0; j < m->n1; j++) {
        double wj = mo->w[j];
        if (mo->active[j] || wj == 0.0)
            continue;
        double bound = (wj > 0.0) ? m->fm[j] : -m->fp[j];
        int face = (wj > 0.0) ? -1 : 1;
        double fj = (j ? tension[j - 1] : 0.0) - (j < n ? tension[j] : 0.0);
        double dt = (bound - fj) / wj;
        if (dt < 0.0) /* already on (round-off beyond) the bound */
            dt = 0.0;
        if (dt < hit_time * (1.0 - m->tie)) {
            hit_time = dt;
            count = 0;
            hits[count] = j;
            faces[count++] = face;
        } else if (dt <= hit_time * (1.0 + m->tie)) {
            hits[count] = j;
            faces[count++] = face;
        }
    }
    *nhits = count;
    return hit_time;
}

/* Move along the motion `mo` for `step` > 0 seconds: slips, tension, eps, legs, energy. */
static cr_status move(cr_solver *sv, const cr_motion *mo, const double *rate, double step)
{
    const cr_model *m = &sv->model;
    cr_state *st = &sv->state;
    int n = m->n, n1 = m->n1, changed = 0, *slip = sv->walk_slip;
    for (int j = 0; j < n1; j++) {
        slip[j] = sign_of(mo->udot[j]);
        changed |= slip[j] != st->slip[j];
    }
    if (changed && cr_record_slip(sv, slip) != CR_OK)
        return CR_NO_MEMORY;
    memcpy(st->velocity, mo->udot, sizeof(double) * (size_t)n1);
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
    if (sv->hooks.on_segment != NULL && sv->hooks.on_segment(sv->hooks.ctx, st->time - step))
        return CR_STOPPED;
    return CR_OK;
}

/* Hold `rate` for `duration`, exactly. Calls hooks.on_segment(t0) after each stretch. */
cr_status cr_advance(cr_solver *sv, const double *rate, double duration)
{
    const cr_model *m = &sv->model;
    const cr_motion *mo = &sv->motion;
    cr_state *st = &sv->state;
    /* loaded once: the stores into the state below could alias them for the compiler */
    struct cr_orbit *const orbit = sv->orbit;
    cr_cache *const cache = sv->cache;
    int n1 = m->n1, nhits;
    cr_status rc;
    memcpy(st->eps_rate, rate, sizeof(double) * (size_t)m->n);
    if (duration == 0.0)
        return CR_OK;
    double remaining = duration;
    for (long it = 0; it < m->max_contacts; it++) {
        rc = cache != NULL ? cr_project_cached(sv, cache, rate, &mo)
                           : cr_project(m, &sv->scratch, st->active, rate, &sv->motion);
        if (rc != CR_OK)
            return rc;
        if (orbit != NULL)
            cr_orbit_projected(sv, mo, it == 0);
        double hit_time = first_contact(sv, mo, &nhits);
        double step = (hit_time <= remaining) ? hit_time : remaining;
        if (orbit != NULL && (rc = cr_orbit_stretch(sv, mo, step, hit_time <= remaining)) != CR_OK)
            return rc;
        if (step > 0.0 && (rc = move(sv, mo, rate, step)) != CR_OK)
            return rc;
        remaining -= step;
        memcpy(st->active, mo->active, sizeof(int) * (size_t)n1);
        if (hit_time > step)
            return CR_OK;
        for (int h = 0; h < nhits; h++)
            st->active[sv->walk_hits[h]] = sv->walk_faces[h];
        cr_snap(m, st->active, st->tension);
        if (remaining <= 0.0) /* the interval ends on a new face */
            return orbit != NULL ? cr_orbit_contact_ends_step(sv, rate) : CR_OK;
    }
    return CR_TOO_MANY_CONTACTS;
}
