/* Closed-loop rollouts over the generated functions (hand-written runtime, not generated).
 *
 * One controller period Ts (sbr_closed_loop_step), in this order:
 *   y_k      the measurement. The paper's full state (no sensing): y_k = x_k + noise_k,
 *            the six states. A sensor set (cfg->sensing, runtime/sensing.py): the plant's
 *            reading of its channels at x_k with u_{k-1} held (a physics engine's own
 *            sensors, or <prefix>_sense_<set> at the plant model's own x_dot), an
 *            incremental encoder's value at the start subtracted, plus noise and bias
 *            (a NaN: a lost reading), an encoder rounded to whole counts, then delayed by
 *            `delay` periods (nothing arrives in the first ones)
 *   EKF      update with y_k (the prediction came from the previous period), channel by
 *            channel when R is diagonal; a sensor set's update skips every channel whose
 *            reading is missing or non-finite (counted), linearising h at u_{k-1}
 *   p_hat    = p_ctrl, with (M_R, L_r) <- the EKF estimate for an E-controller (ESMC, ELQR)
 *   gains    = fixed, or interpolated at p_hat's (M_R, L_r) in a gain table (ELQR)
 *   u_k      = control(s_k, ref_k, p_hat, gains)  (a generated law of derivation/controllers/:
 *              SMC Eqs 61-70, LQR, ...), s_k = y_k (full state) or the EKF's estimate of
 *              the six states (a sensor set); optional wheel-voltage clip
 *   u_plant  = u_k, or through the motors' non-idealities (cfg->actuators): each wheel's
 *              driver dead zone and, as the voltage that gives the same torque (Eqs 43-47:
 *              torque = K_m (v - ...) / r), a dry friction opposing the wheel's speed
 *              relative to the chassis at the period's start
 *   x_{k+1}  = plant.step(x_k, u_plant, d_k, Ts)  (zero-order hold; the plant of
 *              runtime/plants/: a generated model, substeps x rk4_step(.., p_true, ..,
 *              Ts/substeps), or a physics engine; reset from x_0 before the first period)
 * The generated kernels of the period are called in their hoisted form
 * (codegen/hoisting.py): <kernel>_hoisted(.., c) with c = <kernel>_constants(p) computed
 * once per run (the law's and the prediction's from p_ctrl, the plant's from p_true).
 *   EKF      predict with u_k over Ts: ekf_substeps x ekf_predict(.., Ts/ekf_substeps),
 *            Q added once, at the last one (so P_pred = F P F^T + Q, F the whole map's); a
 *            sensor set with bias states predicts its longer xa with its own function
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
  MAX_NZ = SBR_PAPER_MAX_NZ,
  MAX_NXA = SBR_PAPER_MAX_NXA,
  MAX_NC = SBR_PAPER_MAX_NC,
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
/* sense(ctx, z): an engine's own reading of a sensor set's channels at its state now, with
 * the last voltages held (NULL: the rollout computes a generated plant's reading). */
typedef int (*sbr_plant_sense_fn)(void *ctx, double *z);
typedef struct {
  sbr_plant_step_fn step;
  sbr_plant_reset_fn reset;
  void *ctx;
  sbr_plant_sense_fn sense;
} sbr_plant;

/* The generated models as a plant: substeps x <model>_rk4_step over Ts, p the true
 * parameters (NP), called as <model>_rk4_step_hoisted with the run constants c that reset
 * computes. */
typedef struct {
  sbr_fn rk4;       /* <model>_rk4_step_hoisted(x, u, p, d, dt, c) */
  sbr_fn constants; /* <model>_rk4_step_constants(p) -> c */
  const double *p;
  double *c;        /* the run's constants of the step */
  int substeps;
} sbr_generated_plant;

int sbr_generated_plant_reset(void *ctx, const double *x0, double *x) {
  sbr_generated_plant *g = ctx;
  const double *arg[1] = {g->p};
  double *res[1] = {g->c};
  g->constants(arg, res, 0, 0, 0);
  memcpy(x, x0, NX * sizeof(double));
  return 0;
}

int sbr_generated_plant_step(void *ctx, const double *x, const double *u, const double *d,
                             double Ts, double *x_next) {
  const sbr_generated_plant *g = ctx;
  double h = Ts / g->substeps;
  memcpy(x_next, x, NX * sizeof(double));
  for (int s = 0; s < g->substeps; ++s) {
    double tmp[NX];
    const double *arg[6] = {x_next, u, g->p, d, &h, g->c};
    double *res[1] = {tmp};
    g->rk4(arg, res, 0, 0, 0);
    memcpy(x_next, tmp, NX * sizeof(double));
  }
  return 0;
}

/* A sensor set other than the full state (runtime/sensing.py fills it). */
typedef struct {
  int m, nxa, delay;      /* channels, the EKF's state size (NXA + bias states), samples */
  sbr_fn sense;           /* <prefix>_sense_<set>(x, u, p, x_dot) -> z: a generated plant */
  sbr_fn dynamics;        /* the plant model's dynamics(x, u, p, d) -> x_dot (for sense) */
  sbr_fn update;          /* <prefix>_ekf_update_<set>[_bias](xa, P, z, r, valid, u, p) */
  sbr_fn predict;         /* <prefix>_ekf_predict_<set>_bias_hoisted, or NULL: ekf_predict's */
  sbr_fn predict_constants; /* <prefix>_ekf_predict_<set>_bias_constants (with predict) */
  const double *p_plant;  /* the plant's true parameters (NP) */
  const double *r;        /* m: the EKF's measurement variances */
  const double *offsets;  /* (n_steps + 1) x m: noise + bias of each reading; NaN: lost */
  const double *quantum;  /* m: an incremental encoder's count [rad], else 0 */
  const double *zero;     /* m: an encoder's angle at the start, as the EKF's h has it */
  double *ring;           /* (delay + 1) x m: this run's readings in flight */
} sbr_sensing;

/* The motors' non-idealities (runtime/sensing.py fills it); NULL: the paper's ideal ones. */
typedef struct {
  double deadband;       /* V: each wheel's driver gives 0 below it, v - sign(v) deadband above */
  double friction_volts; /* V: r T_c / K_m of the plant's motor, the dry friction as a voltage */
  double friction_speed; /* rad/s: the friction's sign, smoothed linearly below this speed */
  sbr_fn wheel_speeds;   /* <prefix>_wheel_speeds(x, p) -> (omega_l, omega_r) */
  const double *p_plant; /* the plant's true parameters (NP) */
} sbr_actuators;

typedef struct {
  sbr_plant plant;           /* the true plant */
  sbr_fn control;            /* <prefix>_<law>_hoisted(y, ref, p_hat, gains, c) -> (v_theta,
                                v_delta, diag[NDIAG], v_l, v_r): one generated control law */
  sbr_fn control_constants;  /* <prefix>_<law>_constants(p_hat) -> c (its rider aside);
                                NULL: a law without run constants, control the law itself */
  int n_steps, ekf_substeps, estimate, saturate; /* estimate: p_hat's rider from the EKF */
  double Ts, v_max, settle_band, skip;
  const double *p_ctrl, *gains, *Q, *R; /* p: NP; Q: 8x8; R: 6x6 (col-major) */
  const double *ref;         /* n_steps x 6 */
  const double *dist;        /* n_steps x 3, or NULL */
  const double *noise;       /* (n_steps + 1) x 6, or NULL */
  const sbr_schedule *schedule; /* NULL: the fixed gains */
  const sbr_sensing *sensing;   /* NULL: the full state, y = x + noise */
  const sbr_actuators *actuators; /* NULL: ideal motors */
} sbr_cfg;

typedef struct {             /* online summary (what a sweep keeps of a run) */
  double steps_done, fell, last_outside_band, max_abs_v_theta, max_abs_theta_after_skip,
      M_R_hat, L_r_hat, x_wm_end, skipped;
} sbr_summary;

/* What a run carries between periods besides x, xa and P. */
typedef struct {
  int diagonal;                /* R is diagonal (its variances in r): sequential update */
  double r[SBR_PAPER_NX];      /* R's diagonal (the full state's channels) */
  double u_prev[2], d_prev[3]; /* held during the last period (a reading's input) */
  double boot[MAX_NZ];         /* an incremental encoder's reading at the start */
  double p_hat[SBR_PAPER_NP];  /* the controller's parameters: p_ctrl, its rider set per period */
  const double *p_ekf;         /* the EKF's model parameters: p_ctrl (its rider from xa) */
  double law_c[MAX_NC];        /* the law's run constants (of p_ctrl) */
  double predict_c[MAX_NC];    /* the EKF prediction's run constants (of p_ekf) */
  double skipped[MAX_NZ];      /* readings skipped by the EKF, per channel */
  double *z_out, *xhat_out;    /* this period's delivered reading and posterior, or NULL */
} sbr_loop;

static int finite_all(const double *v, int n) { /* branch-free: the compiler vectorises it */
  int ok = 1;
  for (int i = 0; i < n; ++i) ok &= fabs(v[i]) <= DBL_MAX; /* false for NaN and +-Inf */
  return ok;
}

/* The EKF's estimate (n entries) and covariance (n x n) finite. The full state's size is a
 * constant in its branch, so its checks unroll (the loop over a run-time n * n took 148
 * instructions per period, callgrind). */
static int finite_ekf(const double *xa, const double *P, int n) {
  if (n == NXA) return finite_all(xa, NXA) & finite_all(P, NXA * NXA);
  return finite_all(xa, n) & finite_all(P, n * n);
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
 * the batch ekf_update, exact for any R, at a fraction of its operations). Once per run. */
static int diagonal_R(const double *R, double *r) {
  int off = 0; /* branch-free: the compiler unrolls and vectorises it */
  for (int k = 0; k < NX * NX; ++k) off |= (k % (NX + 1) != 0) & (R[k] != 0.0);
  for (int i = 0; i < NX; ++i) r[i] = R[i * (NX + 1)];
  return !off;
}

/* The plant's reading of the sensor set at x with the last input held, the encoders
 * relative to the start (k = 0 records their start). */
static void plant_reading(const sbr_cfg *c, int k, const double *x, sbr_loop *L, double *raw) {
  const sbr_sensing *s = c->sensing;
  if (c->plant.sense) {
    if (c->plant.sense(c->plant.ctx, raw))
      for (int i = 0; i < s->m; ++i) raw[i] = NAN;
  } else {
    double x_dot[NX];
    const double *arg_f[4] = {x, L->u_prev, s->p_plant, L->d_prev};
    double *res_f[1] = {x_dot};
    s->dynamics(arg_f, res_f, 0, 0, 0);
    const double *arg[4] = {x, L->u_prev, s->p_plant, x_dot};
    double *res[1] = {raw};
    s->sense(arg, res, 0, 0, 0);
  }
  for (int i = 0; i < s->m; ++i) {
    if (s->quantum[i] == 0.0) continue;
    if (k == 0) L->boot[i] = raw[i];
    raw[i] -= L->boot[i];
  }
}

/* Period k's measurement of a sensor set: the reading taken now (noise, bias, counts) goes
 * into flight, the one taken `delay` periods ago arrives as z (in the units of h) with its
 * validity; returns the number of channels it lacks. Not inlined (nor actuate): the paper's
 * full-state period then stays one compact block of code, which with the generated
 * kernels it calls is more than the 32 KiB instruction cache holds. */
__attribute__((noinline)) static int sensed(const sbr_cfg *c, int k, const double *x,
                                            sbr_loop *L, double *z, double *valid) {
  const sbr_sensing *s = c->sensing;
  const int m = s->m, slots = s->delay + 1;
  double *now = s->ring + (size_t)(k % slots) * m;
  plant_reading(c, k, x, L, now);
  for (int i = 0; i < m; ++i) {
    now[i] += s->offsets[(size_t)k * m + i];
    if (s->quantum[i] > 0.0) now[i] = nearbyint(now[i] / s->quantum[i]); /* whole counts */
  }
  const double *got = k >= s->delay ? s->ring + (size_t)((k - s->delay) % slots) * m : NULL;
  int missing = 0;
  for (int i = 0; i < m; ++i) {
    double v = got ? got[i] : NAN;
    if (L->z_out) L->z_out[i] = v; /* the raw reading, counts for an encoder */
    if (s->quantum[i] > 0.0) v = v * s->quantum[i] + s->zero[i];
    valid[i] = fabs(v) <= DBL_MAX; /* false for NaN and +-Inf */
    z[i] = valid[i] ? v : 0.0;
    missing += valid[i] == 0.0;
    L->skipped[i] += valid[i] == 0.0;
  }
  return missing;
}

/* The voltages the plant receives for the commanded u (cfg->actuators; x the plant's state
 * at the period's start). */
__attribute__((noinline)) static void actuate(const sbr_cfg *c, const double *x,
                                              const double *u, double *u_plant) {
  const sbr_actuators *a = c->actuators;
  double w[2] = {0.0, 0.0}, v[2] = {0.5 * (u[0] + u[1]), 0.5 * (u[0] - u[1])}; /* Eqs 50-51 */
  if (a->friction_volts > 0.0) {
    const double *arg[2] = {x, a->p_plant};
    double *res[2] = {&w[0], &w[1]};
    a->wheel_speeds(arg, res, 0, 0, 0);
  }
  for (int i = 0; i < 2; ++i) {
    double mag = fmax(fabs(v[i]) - a->deadband, 0.0);
    double sign = fmin(fmax(w[i] / a->friction_speed, -1.0), 1.0);
    v[i] = copysign(mag, v[i]) - a->friction_volts * sign;
  }
  u_plant[0] = v[0] + v[1];
  u_plant[1] = v[0] - v[1];
}

/* replay.c: the EKF's prediction over dt (ekf_substeps steps, Q once at the end). */
void sbr_ekf_predict_span(sbr_fn fn, int n, int substeps, double dt, const double *p,
                          const double *Q, const double *c, double *xa_u, double *P_u,
                          const double *u, double *xa_p, double *P_p);

/* The EKF's prediction over Ts: ekf_substeps steps of its hoisted predict function (Q
 * once, at the end), from (xa_u, P_u) into (xa_p, P_p); n entries of xa. */
static void predict(const sbr_cfg *c, sbr_fn fn, const sbr_loop *L, int n, double *xa_u,
                    double *P_u, const double *u, double *xa_p, double *P_p) {
  sbr_ekf_predict_span(fn, n, c->ekf_substeps, c->Ts, L->p_ekf, c->Q, L->predict_c, xa_u,
                       P_u, u, xa_p, P_p);
}

/* One controller period; returns 0 if upright, 1 if the run fell during it. */
int sbr_closed_loop_step(const sbr_cfg *c, int k, double *x, double *xa, double *P,
                         double *u, double *S, sbr_loop *L) {
  double y[MAX_NZ], xa_u[MAX_NXA], P_u[MAX_NXA * MAX_NXA], innov[MAX_NZ], v[NLAW];
  double *p_hat = L->p_hat;
  double scheduled[MAX_GAINS];
  const sbr_sensing *sn = c->sensing;
  const int n = sn ? sn->nxa : NXA;
  if (!sn) { /* the paper's full state */
    for (int i = 0; i < NX; ++i) y[i] = x[i] + (c->noise ? c->noise[k * NX + i] : 0.0);
    const double *arg[4] = {xa, P, y, L->diagonal ? L->r : c->R};
    double *res[3] = {xa_u, P_u, innov};
    if (L->diagonal)
      sbr_paper_ekf_update_diagonal(arg, res, 0, 0, 0);
    else
      sbr_paper_ekf_update(arg, res, 0, 0, 0);
  } else {
    double valid[MAX_NZ];
    sensed(c, k, x, L, y, valid);
    const double *arg[7] = {xa, P, y, sn->r, valid, L->u_prev, c->p_ctrl};
    double *res[3] = {xa_u, P_u, innov};
    sn->update(arg, res, 0, 0, 0);
    if (L->xhat_out) memcpy(L->xhat_out, xa_u, n * sizeof(double));
  }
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
    const double *arg[5] = {sn ? xa_u : y, c->ref + (size_t)k * NREF, p_hat, gains, L->law_c};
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
  double xn[NX], u_plant[2] = {u[0], u[1]};
  if (c->actuators) actuate(c, x, u, u_plant);
  if (c->plant.step(c->plant.ctx, x, u_plant, d, c->Ts, xn)) xn[0] = NAN; /* a failed step falls */
  /* P_pred straight into P (the update has read it; nothing reads P after a fall) */
  double xa_p[MAX_NXA];
  predict(c, sn && sn->predict ? sn->predict : sbr_paper_ekf_predict_hoisted, L, n, xa_u, P_u,
          u, xa_p, P);
  if (!finite_all(xn, NX) || fabs(xn[0]) >= HALF_PI || !finite_all(u, 2) ||
      !finite_ekf(xa_p, P, n))
    return 1; /* fell: x and xa stay frozen at the last upright values */
  memcpy(x, xn, sizeof xn);
  if (n == NXA) /* the full state's size, known here: copied inline */
    memcpy(xa, xa_p, NXA * sizeof(double));
  else
    memcpy(xa, xa_p, n * sizeof(double));
  memcpy(L->u_prev, u, sizeof L->u_prev);
  memcpy(L->d_prev, d, sizeof L->d_prev);
  return 0;
}

/* The EKF's model and the run constants of the law (of p_ctrl) and of the prediction. */
static void run_constants(const sbr_cfg *c, sbr_loop *L) {
  const sbr_sensing *sn = c->sensing;
  L->p_ekf = c->p_ctrl;
  const double *law_arg[1] = {c->p_ctrl}, *pred_arg[1] = {L->p_ekf};
  double *law[1] = {L->law_c}, *pred[1] = {L->predict_c};
  if (c->control_constants) c->control_constants(law_arg, law, 0, 0, 0);
  if (sn && sn->predict)
    sn->predict_constants(pred_arg, pred, 0, 0, 0);
  else
    sbr_paper_ekf_predict_constants(pred_arg, pred, 0, 0, 0);
}

/* |theta_p - theta_Pd| at period k (the reference's last period for the final state). */
static double pitch_error(const sbr_cfg *c, int k, const double *x) {
  int row = k < c->n_steps ? k : c->n_steps - 1;
  return fabs(x[0] - c->ref[(size_t)row * NREF]);
}

/* A whole run. Any output pointer may be NULL. xa0 and P0 have the EKF's size (NXA, or a
 * sensor set's nxa); xhat_out (n_steps x nxa: the posterior each period) and z_out
 * (n_steps x m: the reading that arrived, NaN where none did) are a sensor set's.
 * Returns the number of completed steps. */
int sbr_rollout(const sbr_cfg *c, const double *x0, const double *xa0, const double *P0,
                double *x_out, double *u_out, double *est_out, double *s_out, double *xhat_out,
                double *z_out, sbr_summary *sum) {
  const int n = c->sensing ? c->sensing->nxa : NXA, m = c->sensing ? c->sensing->m : 0;
  double x[NX], xa[MAX_NXA], P[MAX_NXA * MAX_NXA], u[2], S[2];
  sbr_loop L = {0}; /* every field zero, the output pointers NULL */
  memcpy(L.p_hat, c->p_ctrl, sizeof L.p_hat); /* an E-controller's rider: each period */
  run_constants(c, &L);
  if (!c->sensing) L.diagonal = diagonal_R(c->R, L.r); /* the run's R, looked at once */
  memcpy(x, x0, sizeof x);
  memcpy(xa, xa0, n * sizeof(double));
  int failed = c->plant.reset ? c->plant.reset(c->plant.ctx, x0, x) : 0; /* falls at once */
  memcpy(P, P0, (size_t)n * n * sizeof(double));
  sbr_summary s = {0};
  s.last_outside_band = -1;
  int k;
  if (x_out) memcpy(x_out, x, sizeof x);
  if (est_out) memcpy(est_out, xa + XA_MR, 2 * sizeof(double));
  for (k = 0; k < c->n_steps; ++k) {
    double e = pitch_error(c, k, x);
    if (e > c->settle_band) s.last_outside_band = k;
    if (k * c->Ts >= c->skip && e > s.max_abs_theta_after_skip) s.max_abs_theta_after_skip = e;
    L.z_out = z_out ? z_out + (size_t)k * m : NULL;
    L.xhat_out = xhat_out ? xhat_out + (size_t)k * n : NULL;
    if (failed || sbr_closed_loop_step(c, k, x, xa, P, u, S, &L)) {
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
  for (int i = 0; i < m; ++i) s.skipped += L.skipped[i];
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
    sbr_rollout(&j->cfgs[i], j->x0 + (size_t)i * NX, j->xa0 + (size_t)i * MAX_NXA,
                j->P0 + (size_t)i * MAX_NXA * MAX_NXA, NULL, NULL, NULL, NULL, NULL, NULL,
                &j->sums[i]);
  return NULL;
}

/* n independent runs (summaries only) on n_threads threads; run i's xa0 and P0 start at
 * i * MAX_NXA and i * MAX_NXA^2 (each of its own size). Returns 0 on success. */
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
