/* Cost of each generated function called from C (ns per call), no Python in the loop.
 * Arguments: nominal parameters (from the generated header), a slowly varying state so
 * nothing is constant-folded. The kernels the rollout calls in their hoisted form
 * (codegen/hoisting.py) are timed in both forms, their run constants computed once before
 * the loop. Usage: bench_calls [calls per function]. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "sbr_paper.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
  long n = argc > 1 ? atol(argv[1]) : 200000;
  enum { NX = SBR_PAPER_NX, NXA = SBR_PAPER_NXA };
  double p[SBR_PAPER_NP] = SBR_PAPER_NOMINAL_P;
  double x[NX] = {0.01, 0.02, 0.0, 0.1, 0.05, 0.01}, u[SBR_PAPER_NU] = {1.0, 0.2};
  double d[SBR_PAPER_ND] = {0}, ref[SBR_PAPER_NREF] = {0}, gains[SBR_PAPER_NGAINS] = {2, 1, 1, 1};
  double dt = 1e-3, xa[NXA], P[NXA * NXA] = {0}, Q[NXA * NXA] = {0}, R[NX * NX] = {0}, r[NX];
  double out[NXA * NXA], out2[NXA * NXA], out3[NXA * NXA], sink = 0;
  for (int i = 0; i < NXA; ++i) { P[i * (NXA + 1)] = 1e-2; Q[i * (NXA + 1)] = 1e-8; }
  for (int i = 0; i < NX; ++i) { xa[i] = x[i]; R[i * (NX + 1)] = r[i] = 1e-6; }
  xa[SBR_PAPER_XA_M_R] = p[SBR_PAPER_P_M_R];
  xa[SBR_PAPER_XA_L_r] = p[SBR_PAPER_P_L_r];
  double *o1[1] = {out}, *o3[3] = {out, out2, out3};
  enum { NLAW = 2 * SBR_PAPER_NU + SBR_PAPER_NDIAG }; /* (v_theta, v_delta), diag, (v_l, v_r) */
  double s[NLAW], *o_law[NLAW];
  for (int i = 0; i < NLAW; ++i) o_law[i] = &s[i];
  double c_rk4[SBR_PAPER_MAX_NC], c_smc[SBR_PAPER_MAX_NC], c_pred[SBR_PAPER_MAX_NC];
  {
    const double *a_p[1] = {p};
    double *r_rk4[1] = {c_rk4}, *r_smc[1] = {c_smc}, *r_pred[1] = {c_pred};
    sbr_paper_rk4_step_constants(a_p, r_rk4, 0, 0, 0);
    sbr_paper_smc_constants(a_p, r_smc, 0, 0, 0);
    sbr_paper_ekf_predict_constants(a_p, r_pred, 0, 0, 0);
  }
  enum { NF = 10 };
  const char *names[NF] = {"dynamics", "dynamics_jacobians", "rk4_step", "smc", "ekf_predict",
                           "ekf_update", "ekf_update_diagonal", "rk4_step_hoisted",
                           "smc_hoisted", "ekf_predict_hoisted"};
  for (int f = 0; f < NF; ++f) {
    double t0 = now();
    for (long k = 0; k < n; ++k) {
      x[0] = 0.01 + 1e-9 * (k & 1023);
      xa[0] = x[0];
      const double *a_dyn[4] = {x, u, p, d};
      const double *a_rk4[5] = {x, u, p, d, &dt};
      const double *a_smc[4] = {x, ref, p, gains};
      const double *a_pred[6] = {xa, P, u, p, Q, &dt};
      const double *a_upd[4] = {xa, P, x, R}, *a_diag[4] = {xa, P, x, r};
      const double *h_rk4[6] = {x, u, p, d, &dt, c_rk4}, *h_smc[5] = {x, ref, p, gains, c_smc};
      const double *h_pred[7] = {xa, P, u, p, Q, &dt, c_pred};
      switch (f) {
        case 0: sbr_paper_dynamics(a_dyn, o1, 0, 0, 0); sink += out[1]; break;
        case 1: sbr_paper_dynamics_jacobians(a_dyn, o3, 0, 0, 0); sink += out[7]; break;
        case 2: sbr_paper_rk4_step(a_rk4, o1, 0, 0, 0); sink += out[1]; break;
        case 3: sbr_paper_smc(a_smc, o_law, 0, 0, 0); sink += s[0]; break;
        case 4: sbr_paper_ekf_predict(a_pred, o3, 0, 0, 0); sink += out[0]; break;
        case 5: sbr_paper_ekf_update(a_upd, o3, 0, 0, 0); sink += out[0]; break;
        case 6: sbr_paper_ekf_update_diagonal(a_diag, o3, 0, 0, 0); sink += out[0]; break;
        case 7: sbr_paper_rk4_step_hoisted(h_rk4, o1, 0, 0, 0); sink += out[1]; break;
        case 8: sbr_paper_smc_hoisted(h_smc, o_law, 0, 0, 0); sink += s[0]; break;
        case 9: sbr_paper_ekf_predict_hoisted(h_pred, o3, 0, 0, 0); sink += out[0]; break;
      }
    }
    printf("%s %.1f\n", names[f], (now() - t0) / n * 1e9);
  }
  fprintf(stderr, "checksum %g\n", sink);
  return 0;
}
