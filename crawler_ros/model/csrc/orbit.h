/*
 * The period map's tangent and combinatorial type (docs/model.md, "Exact limit cycles"),
 * internal to the solver: cr_advance() calls these hooks while `sv->orbit` is set.
 *
 * Within one stretch the tension moves at a constant rate v that depends only on the active
 * set and the step's rate, so a perturbation dT of the period's starting tension is carried
 * unchanged; where a stretch ends on face j (F_j = n_j . T reaching a bound) the contact time
 * moves by dt = -(n_j . dT) / w_j, and the rate after it, v+, replaces v- for that time: the
 * perturbation jumps by (v+ - v-) (n_j . dT) / w_j (the saltation of a piecewise-linear flow).
 * J = dT_end / dT_start is the product of those jumps: the A of z -> A z + b, exact.
 */
#ifndef CRAWLER_ORBIT_H
#define CRAWLER_ORBIT_H

#include "solver.h"

/* Exact orbits are solved for at most this many segments (dense N x N matrices). */
#define CR_ORBIT_MAX_SEGMENTS 512

struct cr_orbit {
    int n;
    double *J;       /* n x n, row-major: dT_i / dT_start_c, while the period is played */
    double *u;       /* the pending jump's row (n_j . J) / w_j */
    double *v_minus; /* the tension rate before the pending contact */
    int pending;
    int tangent;     /* propagate J (else: only the type, the stretches, the contacts) */
    long contacts;   /* stretches of the period that ended on a face */
    uint64_t type;   /* hash of the period's combinatorial type so far */
    cr_motion after; /* the projection after a contact that ends a step */
    /* the period's stretches: durations and per-leg slips, for the orbit's own events */
    double *durations;
    int8_t *slips;
    size_t len, cap;
};

/* evolution.c's hooks */
void cr_orbit_projected(cr_solver *sv, const cr_motion *mo, int first_of_step);
cr_status cr_orbit_stretch(cr_solver *sv, const cr_motion *mo, double step, int ends_on_face);
cr_status cr_orbit_contact_ends_step(cr_solver *sv, const double *rate);

/* periodic.c's use: a period begins, with its tangent or only its type */
void cr_orbit_begin(struct cr_orbit *o, int tangent);
long long cr_orbit_events(const struct cr_orbit *o, int n1, double vanish);

/* Small dense linear algebra on n x n row-major matrices (orbit.c). */
/* x = (I - A)^{-1} r by Gaussian elimination with partial pivoting (lu: n x n scratch,
 * piv: n); returns 0 if a pivot is below `singular` (1 is then an eigenvalue of A, to
 * round-off), 1 otherwise. */
int cr_solve_identity_minus(int n, const double *A, const double *r, double *x, double *lu,
                            int *piv, double singular);
/* The spectral radius of A, given in the energy metric (|A| <= 1; work: 2 n x n); 0 when
 * A^n vanishes to round-off. */
double cr_spectral_radius(int n, const double *A, double *work);

#endif
