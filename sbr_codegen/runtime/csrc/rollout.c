/* Closed-loop rollouts over the generated functions (hand-written runtime, not generated).
 *
 * One controller period Ts (sbr_closed_loop_step), in this order:
 *   y_k      = x_k + noise_k                      (measurement: the six states)
 *   EKF      update with y_k (the prediction came from the previous period), channel by
 *            channel when R is diagonal
 *   p_hat    = p_ctrl, with (M_R, L_r) <- the EKF estimate for an E-controller (ESMC, ELQR)
 *   gains    = fixed, or interpolated at p_hat's (M_R, L_r) in a gain table (ELQR)
 *   u_k      = control(y_k, ref_k, p_hat, gains)  (a generated law of derivation/controllers/:
 *              SMC Eqs 61-70, LQR, ...), optional wheel-voltage clip
 *   x_{k+1}  = plant.step(x_k, u_k, d_k, Ts)      (zero-order hold on u_k; the plant of
 *              runtime/plants/: a generated model, substeps x rk4_step(.., p_true, ..,
 *              Ts/substeps), or a physics engine; reset from x_0 before the first period)
 *   EKF      predict with u_k over Ts: ekf_substeps x ekf_predict(.., Ts/ekf_substeps),
 *            Q added once, at the last one (so P_pred = F P F^T + Q, F the whole map's)
 * A run falls when |theta_p| >= pi/2 or any value is non-finite: the state is frozen,
 * the step index is returned, and nothing non-finite is written to the outputs.
 * Batches of independent runs are spread over POSIX threads; the generated functions
 * use no work memory (SZ_W = SZ_IW = 0), so concurrent calls are safe.
 */
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stddef.h>
#include <string.h>

#include "sbr_paper.h" /* generated: prototypes, dimensions and indices */

typedef int (*sbr_fn)(const double **arg, double **res, casadi_int *iw, double *w, int mem);

enum {
  NX = SBR_PAPER_NX,
  NREF = SBR_PAPER_NREF,
  NXA = SBR_PAPER_NXA,
  NP = SBR_PAPER_NP,
  IDX_MR = SBR_PAPER_P_M_R,
  IDX_LR = SBR_PAPER_P_L_r,
  XA_MR = SBR_PAPER_XA_M_R,
  XA_LR = SBR_PAPER_XA_L_r,
  MAX_GAINS = SBR_PAPER_MAX_NGAINS,
  /* A control law's results: (v_theta, v_delta), diag[NDIAG], (v_l, v_r). */
  NLAW = 2 * SBR_PAPER_NU + SBR_PAPER_NDIAG
};
static const double HALF_PI = 1.57079632679489661923;

/* Gains as a function of the rider: a table on a grid uniform in sqrt(M_R) and sqrt(L_r),
 * nodes from 0 to the maxima, [M_R][L_r][gain] row-major, interpolated bilinearly in the
 * square roots and clamped to the grid (lqr.py explains the choice). */
typedef struct {
  const double *table;
  int n_M_R, n_L_r, n_gains;
  double sqrt_M_R_max, sqrt_L_r_max;
} sbr_schedule;

/* A plant (runtime/plants/): whatever advances the true state one controller period
 * given the held voltages. step(ctx, x, u, d, Ts, x_next) writes the six states after Ts
 * from x (a stateful plant, e.g. a physics engine, advances its own state and writes its
 * measurement of the six states); reset(ctx, x0, x) puts it at the initial state before
 * the first period and writes what it measures there into x, the state the first period
 * starts from (NULL for a stateless plant: x = x0). ctx is the run's own (one per run, so batches
 * on threads share nothing mutable). Both return 0 on success. */
typedef int (*sbr_plant_step_fn)(void *ctx, const double *x, const double *u, const double *d,
                                 double Ts, double *x_next);
typedef int (*sbr_plant_reset_fn)(void *ctx, const double *x0, double *x);
typedef struct {
  sbr_plant_step_fn step;
  sbr_plant_reset_fn reset;
  void *ctx;
} sbr_plant;

/* The generated models as a plant: substeps x <model>_rk4_step over Ts, p the true
 * parameters (NP). */
typedef struct {
  sbr_fn rk4;
  const double *p;
  int substeps;
} sbr_generated_plant;

int sbr_generated_plant_step(void *ctx, const double *x, const double *u, const double *d,
                             double Ts, double *x_next) {
  const sbr_generated_plant *g = ctx;
  double h = Ts / g->substeps;
  memcpy(x_next, x, NX * sizeof(double));
  for (int s = 0; s < g->substeps; ++s) {
    double tmp[NX];
    const double *arg[5] = {x_next, u, g->p, d, &h};
    double *res[1] = {tmp};
    g->rk4(arg, res, 0, 0, 0);
    memcpy(x_next, tmp, NX * sizeof(double));
  }
  return 0;
}

typedef struct {
  sbr_plant plant;           /* the true plant */
  sbr_fn control;            /* <prefix>_<law>(y, ref, p_hat, gains) -> (v_theta, v_delta,
                                diag[NDIAG], v_l, v_r): one generated control law */
  int n_steps, ekf_substeps, estimate, saturate; /* estimate: p_hat's rider from the EKF */
  double Ts, v_max, settle_band, skip;
  const double *p_ctrl, *gains, *Q, *R; /* p: NP; Q: 8x8; R: 6x6 (col-major) */
  const double *ref;         /* n_steps x 6 */
  const double *dist;        /* n_steps x 3, or NULL */
  const double *noise;       /* (n_steps + 1) x 6, or NULL */
  const sbr_schedule *schedule; /* NULL: the fixed gains */
} sbr_cfg;

typedef struct {             /* online summary (what a sweep keeps of a run) */
  double steps_done, fell, last_outside_band, max_abs_v_theta, max_abs_theta_after_skip,
      M_R_hat, L_r_hat, x_wm_end;
} sbr_summary;

static int finite_all(const double *v, int n) { /* branch-free: the compiler vectorises it */
  int ok = 1;
  for (int i = 0; i < n; ++i) ok &= fabs(v[i]) <= DBL_MAX; /* false for NaN and +-Inf */
  return ok;
}

static double grid_position(double value, double sqrt_max, int n, int *cell) {
  double f = sqrt(fmax(value, 0.0)) / sqrt_max * (n - 1);
  f = fmin(f, n - 1.0);
  *cell = (int)f < n - 2 ? (int)f : n - 2;
  return f - *cell;
}

/* The scheduled gains at rider (M_R, L_r) (n_M_R, n_L_r >= 2). */
void sbr_scheduled_gains(const sbr_schedule *s, double M_R, double L_r, double *gains) {
  int i, j;
  double a = grid_position(M_R, s->sqrt_M_R_max, s->n_M_R, &i);
  double b = grid_position(L_r, s->sqrt_L_r_max, s->n_L_r, &j);
  const double *g00 = s->table + ((size_t)i * s->n_L_r + j) * s->n_gains;
  const double *g01 = g00 + s->n_gains, *g10 = g00 + (size_t)s->n_L_r * s->n_gains;
  const double *g11 = g10 + s->n_gains;
  for (int k = 0; k < s->n_gains; ++k)
    gains[k] = (1 - a) * ((1 - b) * g00[k] + b * g01[k]) + a * ((1 - b) * g10[k] + b * g11[k]);
}

/* 1 if the measurement covariance R (NX x NX) is diagonal, with its diagonal in r; else 0.
 * The EKF update then runs channel by channel (ekf_update_diagonal: the same posterior as
 * the batch ekf_update, exact for any R, at a fraction of its operations). */
static int diagonal_R(const double *R, double *r) {
  int off = 0; /* branch-free: the compiler unrolls and vectorises it */
  for (int k = 0; k < NX * NX; ++k) off |= (k % (NX + 1) != 0) & (R[k] != 0.0);
  for (int i = 0; i < NX; ++i) r[i] = R[i * (NX + 1)];
  return !off;
}

/* One controller period; returns 0 if upright, 1 if the run fell during it. */
int sbr_closed_loop_step(const sbr_cfg *c, int k, double *x, double *xa, double *P,
                         double *u, double *S) {
  double y[NX], xa_u[NXA], P_u[NXA * NXA], innov[NX], p_hat[NP], v[NLAW], scheduled[MAX_GAINS];
  for (int i = 0; i < NX; ++i) y[i] = x[i] + (c->noise ? c->noise[k * NX + i] : 0.0);
  {
    double r[NX]; /* a diagonal R: its variances, for the sequential update */
    const int diagonal = diagonal_R(c->R, r);
    const double *arg[4] = {xa, P, y, diagonal ? r : c->R};
    double *res[3] = {xa_u, P_u, innov};
    if (diagonal)
      sbr_paper_ekf_update_diagonal(arg, res, 0, 0, 0);
    else
      sbr_paper_ekf_update(arg, res, 0, 0, 0);
  }
  memcpy(p_hat, c->p_ctrl, sizeof p_hat);
  if (c->estimate) { /* ekf_update keeps the estimates physical (M_R, L_r >= 0) */
    p_hat[IDX_MR] = xa_u[XA_MR];
    p_hat[IDX_LR] = xa_u[XA_LR];
  }
  const double *gains = c->gains;
  if (c->schedule) {
    sbr_scheduled_gains(c->schedule, p_hat[IDX_MR], p_hat[IDX_LR], scheduled);
    gains = scheduled;
  }
  {
    const double *arg[4] = {y, c->ref + (size_t)k * NREF, p_hat, gains};
    double *res[NLAW];
    for (int i = 0; i < NLAW; ++i) res[i] = &v[i];
    c->control(arg, res, 0, 0, 0);
  }
  if (c->saturate) { /* clip each wheel's voltage, then recombine (Eqs 50-51) */
    double vl = fmin(fmax(v[4], -c->v_max), c->v_max), vr = fmin(fmax(v[5], -c->v_max), c->v_max);
    v[0] = vl + vr;
    v[1] = vl - vr;
  }
  u[0] = v[0];
  u[1] = v[1];
  S[0] = v[2];
  S[1] = v[3];
  const double zero_d[3] = {0.0, 0.0, 0.0};
  const double *d = c->dist ? c->dist + (size_t)k * 3 : zero_d;
  double xn[NX];
  if (c->plant.step(c->plant.ctx, x, u, d, c->Ts, xn)) xn[0] = NAN; /* a failed step falls */
  double xa_p[NXA], P_p[NXA * NXA], h_ekf = c->Ts / c->ekf_substeps;
  for (int s = 0; s < c->ekf_substeps; ++s) {
    static const double no_Q[NXA * NXA] = {0};
    const double *Q = s + 1 < c->ekf_substeps ? no_Q : c->Q; /* Q once per Ts, at the end */
    const double *arg[6] = {xa_u, P_u, u, c->p_ctrl, Q, &h_ekf};
    double *res[2] = {xa_p, P_p};
    sbr_paper_ekf_predict(arg, res, 0, 0, 0);
    if (s + 1 < c->ekf_substeps) { /* the next substep starts where this one ended */
      memcpy(xa_u, xa_p, sizeof xa_p);
      memcpy(P_u, P_p, sizeof P_p);
    }
  }
  if (!finite_all(xn, NX) || fabs(xn[0]) >= HALF_PI || !finite_all(u, 2) ||
      !finite_all(xa_p, NXA) || !finite_all(P_p, NXA * NXA))
    return 1; /* fell: x, xa, P stay frozen at the last upright values */
  memcpy(x, xn, sizeof xn);
  memcpy(xa, xa_p, sizeof xa_p);
  memcpy(P, P_p, sizeof P_p);
  return 0;
}

/* |theta_p - theta_Pd| at period k (the reference's last period for the final state). */
static double pitch_error(const sbr_cfg *c, int k, const double *x) {
  int row = k < c->n_steps ? k : c->n_steps - 1;
  return fabs(x[0] - c->ref[(size_t)row * NREF]);
}

/* A whole run. Any output pointer may be NULL. Returns the number of completed steps. */
int sbr_rollout(const sbr_cfg *c, const double *x0, const double *xa0, const double *P0,
                double *x_out, double *u_out, double *est_out, double *s_out,
                sbr_summary *sum) {
  double x[NX], xa[NXA], P[NXA * NXA], u[2], S[2];
  memcpy(x, x0, sizeof x);
  memcpy(xa, xa0, sizeof xa);
  int failed = c->plant.reset ? c->plant.reset(c->plant.ctx, x0, x) : 0; /* falls at once */
  memcpy(P, P0, sizeof P);
  sbr_summary s = {0};
  s.last_outside_band = -1;
  int k;
  if (x_out) memcpy(x_out, x, sizeof x);
  if (est_out) memcpy(est_out, xa + XA_MR, 2 * sizeof(double));
  for (k = 0; k < c->n_steps; ++k) {
    double e = pitch_error(c, k, x);
    if (e > c->settle_band) s.last_outside_band = k;
    if (k * c->Ts >= c->skip && e > s.max_abs_theta_after_skip) s.max_abs_theta_after_skip = e;
    if (failed || sbr_closed_loop_step(c, k, x, xa, P, u, S)) {
      s.fell = 1.0;
      break;
    }
    if (fabs(u[0]) > s.max_abs_v_theta) s.max_abs_v_theta = fabs(u[0]);
    if (x_out) memcpy(x_out + (size_t)(k + 1) * NX, x, sizeof x);
    if (u_out) memcpy(u_out + (size_t)k * 2, u, sizeof u);
    if (est_out) memcpy(est_out + (size_t)(k + 1) * 2, xa + XA_MR, 2 * sizeof(double));
    if (s_out) memcpy(s_out + (size_t)k * 2, S, sizeof S);
  }
  if (!s.fell && pitch_error(c, k, x) > c->settle_band) s.last_outside_band = k;
  s.steps_done = k;
  s.M_R_hat = xa[XA_MR];
  s.L_r_hat = xa[XA_LR];
  s.x_wm_end = x[2];
  if (sum) *sum = s;
  return k;
}

typedef struct {
  const sbr_cfg *cfgs;
  const double *x0, *xa0, *P0;
  sbr_summary *sums;
  int n, stride, start;
} batch_job;

static void *batch_worker(void *arg) {
  batch_job *j = arg;
  for (int i = j->start; i < j->n; i += j->stride)
    sbr_rollout(&j->cfgs[i], j->x0 + (size_t)i * NX, j->xa0 + (size_t)i * NXA,
                j->P0 + (size_t)i * NXA * NXA, NULL, NULL, NULL, NULL, &j->sums[i]);
  return NULL;
}

/* n independent runs (summaries only) on n_threads threads. Returns 0 on success. */
int sbr_rollout_batch(int n, const sbr_cfg *cfgs, const double *x0, const double *xa0,
                      const double *P0, sbr_summary *sums, int n_threads) {
  if (n_threads < 1) n_threads = 1;
  if (n_threads > 64) n_threads = 64;
  pthread_t th[64];
  batch_job jobs[64];
  for (int t = 0; t < n_threads; ++t) {
    jobs[t] = (batch_job){cfgs, x0, xa0, P0, sums, n, n_threads, t};
    if (t > 0 && pthread_create(&th[t], NULL, batch_worker, &jobs[t]) != 0) return 1;
  }
  batch_worker(&jobs[0]);
  for (int t = 1; t < n_threads; ++t) pthread_join(th[t], NULL);
  return 0;
}
