/* A generated model whose state extends the paper's six as a plant of the rollout
 * (hand-written runtime, not generated): paper_inductance, whose armature currents i_L,
 * i_R are two more states (derivation/inductance.py).
 *
 * The plant keeps the model's whole state (nx entries; the paper's six come first, which
 * codegen/models.py checks) and reports the six to the rollout, as the MuJoCo plant
 * reports its measurement: the controllers and the EKF see only those. One period:
 * substeps x <model>_rk4_step(state, u, p, d, Ts / substeps) on the whole state, u held
 * (as <model>_rk4_step_hoisted with the run constants that reset computes).
 * Reset puts the six at x0 and the extra states at 0; with a quasi_static function the
 * first step then sets them to <model>_quasi_static(x0, u_0, p) (paper_inductance: Eq 43's
 * currents at the first voltages, those of the paper's model), before it integrates.
 * sbr_extended_plant_step / _reset have the sbr_plant signatures of rollout.c.
 */
#include <string.h>

#include "sbr_paper.h" /* generated: the paper's dimensions (what the plant reports) */

typedef int (*sbr_fn)(const double **arg, double **res, casadi_int *iw, double *w, int mem);

enum { NX = SBR_PAPER_NX };

typedef struct {
  sbr_fn rk4;          /* <model>_rk4_step_hoisted(x[nx], u, p, d, dt, c) -> x_next[nx] */
  sbr_fn constants;    /* <model>_rk4_step_constants(p) -> c */
  sbr_fn quasi_static; /* <model>_quasi_static(x[NX], u, p) -> the extra states; NULL: 0 */
  const double *p;     /* the true parameters */
  int substeps, nx;
  int fresh;           /* reset, and the extra states not yet set from the first voltages */
  double *state;       /* nx: the model's whole state */
  double *c;           /* the step's run constants */
} sbr_extended_plant;

int sbr_extended_plant_reset(void *ctx, const double *x0, double *x) {
  sbr_extended_plant *g = ctx;
  const double *arg[1] = {g->p};
  double *res[1] = {g->c};
  g->constants(arg, res, 0, 0, 0);
  memcpy(g->state, x0, NX * sizeof(double));
  memset(g->state + NX, 0, (size_t)(g->nx - NX) * sizeof(double));
  g->fresh = 1;
  memcpy(x, x0, NX * sizeof(double));
  return 0;
}

int sbr_extended_plant_step(void *ctx, const double *x, const double *u, const double *d,
                            double Ts, double *x_next) {
  sbr_extended_plant *g = ctx;
  (void)x; /* the plant advances its own state (x is what it reported last) */
  if (g->fresh && g->quasi_static) {
    const double *arg[3] = {g->state, u, g->p};
    double *res[1] = {g->state + NX};
    g->quasi_static(arg, res, 0, 0, 0);
  }
  g->fresh = 0;
  double h = Ts / g->substeps, tmp[g->nx];
  for (int s = 0; s < g->substeps; ++s) {
    const double *arg[6] = {g->state, u, g->p, d, &h, g->c};
    double *res[1] = {tmp};
    g->rk4(arg, res, 0, 0, 0);
    memcpy(g->state, tmp, (size_t)g->nx * sizeof(double));
  }
  memcpy(x_next, g->state, NX * sizeof(double));
  return 0;
}
