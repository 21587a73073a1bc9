/* The EKF over a recorded log (hand-written runtime, not generated; runtime/replay.py
 * fills the configuration).
 *
 * Row k of a log holds the time t_k, the voltages u_k commanded then and the reading z_k
 * that reached the EKF then (valid_k: which channels). As in the closed loop
 * (rollout.c's sbr_closed_loop_step), per row:
 *   S_k      the innovation's covariance at the prediction: H P H^T + diag(r), H = dh/dxa
 *            (a sensor set's generated innovation_covariance; the full state's H = [I 0],
 *            so S = P[0:6, 0:6] + diag(r))
 *   EKF      update with z_k, linearising h at u_{k-1} (u_{-1} = 0), skipping the channels
 *            that are not valid; the full state's update has no mask, so a row of it with a
 *            missing channel is skipped whole (the EKF predicts through it)
 *   EKF      predict with u_k over t_{k+1} - t_k: ekf_substeps x predict, Q once at the end
 *            (sbr_ekf_predict_span, shared with the rollout)
 * The pass stops at the first non-finite estimate (a log the model cannot follow) and
 * returns the rows done.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "sbr_paper.h"

typedef int (*sbr_fn)(const double **arg, double **res, casadi_int *iw, double *w, int mem);

enum { NX = SBR_PAPER_NX, MAX_NZ = SBR_PAPER_MAX_NZ, MAX_NXA = SBR_PAPER_MAX_NXA };

/* The prediction over dt: substeps steps of fn (Q added once, at the last), from
 * (xa_u, P_u) into (xa_p, P_p); n entries of xa. xa_u and P_u are overwritten between
 * substeps. */
void sbr_ekf_predict_span(sbr_fn fn, int n, int substeps, double dt, const double *p,
                          const double *Q, double *xa_u, double *P_u, const double *u,
                          double *xa_p, double *P_p) {
  static const double no_Q[MAX_NXA * MAX_NXA] = {0};
  double h = dt / substeps;
  for (int s = 0; s < substeps; ++s) {
    const double *arg[6] = {xa_u, P_u, u, p, s + 1 < substeps ? no_Q : Q, &h};
    double *res[2] = {xa_p, P_p};
    fn(arg, res, 0, 0, 0);
    if (s + 1 < substeps) { /* the next substep starts where this one ended */
      memcpy(xa_u, xa_p, n * sizeof(double));
      memcpy(P_u, P_p, (size_t)n * n * sizeof(double));
    }
  }
}

typedef struct {
  int n_rows, m, nxa, nxa_h, substeps; /* nxa_h: the xa that h reads (NXA + the set's biases) */
  sbr_fn update;     /* <prefix>_ekf_update_<set>[_bias](xa, P, z, r, valid, u, p); NULL:
                        the full state's ekf_update_diagonal */
  sbr_fn predict;    /* <prefix>_ekf_predict_<set>_bias, or NULL: ekf_predict */
  sbr_fn covariance; /* <prefix>_innovation_covariance_<set>(xa, P, r, u, p); NULL: full state */
  const double *p, *Q, *r; /* p: NP; Q: nxa x nxa (col-major); r: m */
  const double *t, *u, *z, *valid; /* n_rows; n_rows x 2; n_rows x m (z finite where valid) */
} sbr_replay_cfg;

static int finite_all(const double *v, int n) {
  int ok = 1;
  for (int i = 0; i < n; ++i) ok &= fabs(v[i]) <= DBL_MAX;
  return ok;
}

/* The innovation's covariance at the prediction (xa, P of nxa entries) into S (m x m). */
static void innovation_covariance(const sbr_replay_cfg *c, const double *xa, const double *P,
                                  const double *u_prev, double *S) {
  if (!c->covariance) { /* y = x: H = [I 0] */
    for (int i = 0; i < NX; ++i)
      for (int j = 0; j < NX; ++j) S[i + j * NX] = P[i + j * c->nxa] + (i == j ? c->r[i] : 0.0);
    return;
  }
  double xa_h[MAX_NXA] = {0.0}, P_h[MAX_NXA * MAX_NXA] = {0.0}; /* unestimated biases: 0 */
  memcpy(xa_h, xa, c->nxa * sizeof(double));
  for (int j = 0; j < c->nxa; ++j)
    memcpy(P_h + (size_t)j * c->nxa_h, P + (size_t)j * c->nxa, c->nxa * sizeof(double));
  const double *arg[5] = {xa_h, P_h, c->r, u_prev, c->p};
  double *res[1] = {S};
  c->covariance(arg, res, 0, 0, 0);
}

/* The pass (module comment). xa0, P0: the prediction at row 0. Outputs, each may be NULL:
 * xa_out (n_rows x nxa, the posterior), pdiag_out (n_rows x nxa, its variances), innov_out
 * (n_rows x m, z - h at the prediction, 0 where skipped), S_out (n_rows x m x m, col-major
 * per row), used_out (n_rows x m: 1 where the channel updated the estimate). */
int sbr_replay(const sbr_replay_cfg *c, const double *xa0, const double *P0, double *xa_out,
               double *pdiag_out, double *innov_out, double *S_out, double *used_out) {
  const int n = c->nxa, m = c->m;
  double xa[MAX_NXA], P[MAX_NXA * MAX_NXA], xa_u[MAX_NXA], P_u[MAX_NXA * MAX_NXA];
  double innov[MAX_NZ], S[MAX_NZ * MAX_NZ], used[MAX_NZ];
  const double zero_u[2] = {0.0, 0.0};
  memcpy(xa, xa0, n * sizeof(double));
  memcpy(P, P0, (size_t)n * n * sizeof(double));
  for (int k = 0; k < c->n_rows; ++k) {
    const double *u_prev = k ? c->u + (size_t)(k - 1) * 2 : zero_u;
    const double *z = c->z + (size_t)k * m, *valid = c->valid + (size_t)k * m;
    innovation_covariance(c, xa, P, u_prev, S);
    if (c->update) {
      const double *arg[7] = {xa, P, z, c->r, valid, u_prev, c->p};
      double *res[3] = {xa_u, P_u, innov};
      c->update(arg, res, 0, 0, 0);
      memcpy(used, valid, m * sizeof(double));
    } else {
      int all = 1;
      for (int i = 0; i < m; ++i) all &= valid[i] != 0.0;
      if (all) {
        const double *arg[4] = {xa, P, z, c->r};
        double *res[3] = {xa_u, P_u, innov};
        sbr_paper_ekf_update_diagonal(arg, res, 0, 0, 0);
      } else {
        memcpy(xa_u, xa, n * sizeof(double));
        memcpy(P_u, P, (size_t)n * n * sizeof(double));
        memset(innov, 0, m * sizeof(double));
      }
      for (int i = 0; i < m; ++i) used[i] = all;
    }
    if (!finite_all(xa_u, n) || !finite_all(P_u, n * n) || !finite_all(S, m * m)) return k;
    if (xa_out) memcpy(xa_out + (size_t)k * n, xa_u, n * sizeof(double));
    if (pdiag_out)
      for (int i = 0; i < n; ++i) pdiag_out[(size_t)k * n + i] = P_u[i * (n + 1)];
    if (innov_out) memcpy(innov_out + (size_t)k * m, innov, m * sizeof(double));
    if (S_out) memcpy(S_out + (size_t)k * m * m, S, (size_t)m * m * sizeof(double));
    if (used_out) memcpy(used_out + (size_t)k * m, used, m * sizeof(double));
    if (k + 1 < c->n_rows)
      sbr_ekf_predict_span(c->predict ? c->predict : sbr_paper_ekf_predict, n, c->substeps,
                           c->t[k + 1] - c->t[k], c->p, c->Q, xa_u, P_u, c->u + (size_t)k * 2,
                           xa, P);
  }
  return c->n_rows;
}
