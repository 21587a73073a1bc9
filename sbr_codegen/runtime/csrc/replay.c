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
 *
 * sbr_replay_tangent is the same pass with, per fitted constant (a direction), the
 * tangents dxa/dtheta and dP/dtheta carried through every update and prediction by the
 * generated forward sensitivities (codegen/replay_functions.py: replay_update_<set>,
 * replay_predict), returning the whitened innovations e_k = L_k^-1 nu_k and de_k/dtheta.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "sbr_paper.h"

typedef int (*sbr_fn)(const double **arg, double **res, casadi_int *iw, double *w, int mem);

enum { NX = SBR_PAPER_NX, NP = SBR_PAPER_NP, MAX_NZ = SBR_PAPER_MAX_NZ,
       MAX_NXA = SBR_PAPER_MAX_NXA };

/* The prediction over dt: substeps steps of fn (Q added once, at the last), from
 * (xa_u, P_u) into (xa_p, P_p); n entries of xa. xa_u and P_u are overwritten between
 * substeps. c: a hoisted fn's run constants (<fn>_constants(p)), or NULL for fn itself. */
void sbr_ekf_predict_span(sbr_fn fn, int n, int substeps, double dt, const double *p,
                          const double *Q, const double *c, double *xa_u, double *P_u,
                          const double *u, double *xa_p, double *P_p) {
  static const double no_Q[MAX_NXA * MAX_NXA] = {0};
  double h = dt / substeps;
  for (int s = 0; s < substeps; ++s) {
    const double *arg[7] = {xa_u, P_u, u, p, s + 1 < substeps ? no_Q : Q, &h, c};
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
  sbr_fn update_tangent;  /* <prefix>_replay_update_<set>[_bias] (sbr_replay_tangent only) */
  sbr_fn predict_tangent; /* <prefix>_replay_predict[_<set>_bias] */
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
                           c->t[k + 1] - c->t[k], c->p, c->Q, NULL, xa_u, P_u,
                           c->u + (size_t)k * 2, xa, P);
  }
  return c->n_rows;
}

/* One direction's tangent state: dxa (nxa) and dP (nxa x nxa, col-major). */
typedef struct {
  double dxa[MAX_NXA], dP[MAX_NXA * MAX_NXA];
} sbr_tangent;

/* The prediction over dt with the tangents of n_dir directions (as sbr_ekf_predict_span):
 * (xa_u, P_u, t_u) into (xa_p, P_p, t_p); the inputs are overwritten between substeps. */
static void predict_tangent_span(const sbr_replay_cfg *c, int n_dir, double dt,
                                 const double *dp, const double *u, double *xa_u, double *P_u,
                                 sbr_tangent *t_u, double *xa_p, double *P_p, sbr_tangent *t_p) {
  static const double no_Q[MAX_NXA * MAX_NXA] = {0};
  const int n = c->nxa;
  double h = dt / c->substeps;
  for (int s = 0; s < c->substeps; ++s) {
    for (int j = 0; j < n_dir; ++j) { /* the nominal outputs are the same in every call */
      const double *arg[9] = {xa_u, P_u, u, c->p, s + 1 < c->substeps ? no_Q : c->Q, &h,
                              t_u[j].dxa, t_u[j].dP, dp + (size_t)j * NP};
      double *res[4] = {xa_p, P_p, t_p[j].dxa, t_p[j].dP};
      c->predict_tangent(arg, res, 0, 0, 0);
    }
    if (s + 1 < c->substeps) {
      memcpy(xa_u, xa_p, n * sizeof(double));
      memcpy(P_u, P_p, (size_t)n * n * sizeof(double));
      memcpy(t_u, t_p, (size_t)n_dir * sizeof(sbr_tangent));
    }
  }
}

/* The pass with sensitivities (module comment). n_dir (1..NP) directions; per direction j:
 * dxa0 + j nxa (the prediction's tangent at row 0; dP0 = 0), dp + j NP (p's), dz + j m (the
 * readings', constant over the rows). Outputs: e_out (n_rows x m, the whitened innovations,
 * 0 where skipped), de_out (n_rows x m x n_dir, row-major: de_k,i / dtheta_j). */
int sbr_replay_tangent(const sbr_replay_cfg *c, int n_dir, const double *xa0, const double *P0,
                       const double *dxa0, const double *dp, const double *dz, double *e_out,
                       double *de_out) {
  const int n = c->nxa, m = c->m;
  sbr_tangent t[NP], t_u[NP];
  double xa[MAX_NXA], P[MAX_NXA * MAX_NXA], xa_u[MAX_NXA], P_u[MAX_NXA * MAX_NXA];
  double e[MAX_NZ], de[MAX_NZ];
  if (n_dir < 1 || n_dir > NP) return -1;
  memcpy(xa, xa0, n * sizeof(double));
  memcpy(P, P0, (size_t)n * n * sizeof(double));
  memset(t, 0, sizeof t);
  for (int j = 0; j < n_dir; ++j) memcpy(t[j].dxa, dxa0 + (size_t)j * n, n * sizeof(double));
  const double zero_u[2] = {0.0, 0.0};
  for (int k = 0; k < c->n_rows; ++k) {
    const double *u_prev = k ? c->u + (size_t)(k - 1) * 2 : zero_u;
    const double *z = c->z + (size_t)k * m, *valid = c->valid + (size_t)k * m;
    int all = 1;
    for (int i = 0; i < m; ++i) all &= valid[i] != 0.0;
    int finite = 1;
    if (c->update || all) { /* the full state's (update NULL) has no mask: skipped whole */
      for (int j = 0; j < n_dir; ++j) {
        const double *arg[11] = {xa, P, z, c->r, valid, u_prev, c->p, t[j].dxa, t[j].dP,
                                 dp + (size_t)j * NP, dz + (size_t)j * m};
        double *res[6] = {xa_u, P_u, e, t_u[j].dxa, t_u[j].dP, de};
        c->update_tangent(arg, res, 0, 0, 0);
        finite &= finite_all(t_u[j].dxa, n) & finite_all(t_u[j].dP, n * n) & finite_all(de, m);
        for (int i = 0; i < m; ++i) de_out[((size_t)k * m + i) * n_dir + j] = de[i];
      }
    } else {
      memcpy(xa_u, xa, n * sizeof(double));
      memcpy(P_u, P, (size_t)n * n * sizeof(double));
      memcpy(t_u, t, (size_t)n_dir * sizeof(sbr_tangent));
      memset(e, 0, m * sizeof(double));
      memset(de_out + (size_t)k * m * n_dir, 0, (size_t)m * n_dir * sizeof(double));
    }
    if (!finite || !finite_all(xa_u, n) || !finite_all(P_u, n * n) || !finite_all(e, m))
      return k;
    memcpy(e_out + (size_t)k * m, e, m * sizeof(double));
    if (k + 1 < c->n_rows)
      predict_tangent_span(c, n_dir, c->t[k + 1] - c->t[k], dp, c->u + (size_t)k * 2, xa_u,
                           P_u, t_u, xa, P, t);
  }
  return c->n_rows;
}
