/* Closed loop of an exported controller (sbr-codegen export) on the project's plant, and
 * the controller's cost per step. Not part of the export: a host harness for tests and
 * the benchmark. Links the export's sources and the runtime library's generated plant
 * (sbr_paper_rk4_step, the true robot of the simulations).
 *
 * stdin (native binary): int32 n_steps, int32 substeps, int32 timing_reps, double Ts,
 *   double p_true[NP], double x0[NX], double ref[n_steps * NREF] (NREF = 6).
 * stdout (native binary): int32 state_size (sbr_esmc_state_size()), int32 steps_done,
 *   double x[(done + 1) * 6], u[done * 2],
 *   est[(done + 1) * 2], double ns_per_step, double ns_per_step_ftz, int32 ftz_same_u.
 *   ns_per_step: best of timing_reps replays of the recorded measurements through a fresh
 *   state (-1 if timing_reps = 0). ns_per_step_ftz: the same with subnormal numbers
 *   flushed to zero (x86 FTZ/DAZ; -1 where unavailable); ftz_same_u: 1 if those replays
 *   gave the closed loop's voltages bit for bit, 0 if not, -1 if not run.
 * The controller is initialised with sbr_esmc_init_default; y = x (no noise), d = 0.
 * A run stops when |theta_p| >= pi/2, a value is non-finite or a step fails.
 * Exit status 0, 2 on malformed input. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "sbr_esmc.h"
#include "sbr_paper.h" /* generated: the plant's prototypes and dimensions */

#if defined(__SSE2__)
#include <xmmintrin.h>
enum { HAVE_FTZ = 1 };
static void flush_subnormals(int on) { /* MXCSR bits FTZ (15) and DAZ (6) */
  unsigned csr = _mm_getcsr();
  _mm_setcsr(on ? (csr | 0x8040u) : (csr & ~0x8040u));
}
#else
enum { HAVE_FTZ = 0 };
static void flush_subnormals(int on) { (void)on; }
#endif

enum { NX = SBR_PAPER_NX, NU = SBR_PAPER_NU, NP = SBR_PAPER_NP, ND = SBR_PAPER_ND };
enum { NREF = SBR_ESMC_NREF };
/* y = x and u feed the plant: the controller's sizes must be the plant's. */
typedef char same_sizes[SBR_ESMC_NX == SBR_PAPER_NX && SBR_ESMC_NU == SBR_PAPER_NU ? 1 : -1];

static int read_all(void *dst, size_t size, size_t n) { return fread(dst, size, n, stdin) == n; }

static double seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Best ns per step of `reps` replays of `done` recorded steps; sets *same to whether the
 * voltages equal `us` (the closed loop's) bit for bit. */
static double replay(void *state, int32_t reps, int32_t done, const sbr_real *ys,
                     const sbr_real *refs, const double *us, int *same) {
  double best = -1.0;
  sbr_real u[NU];
  *same = 1;
  for (int32_t r = 0; r < reps; ++r) {
    sbr_esmc_init_default(state);
    double t0 = seconds();
    for (int32_t k = 0; k < done; ++k) {
      sbr_esmc_step(state, ys + k * NX, refs + k * NREF, u);
      if ((double)u[0] != us[k * NU] || (double)u[1] != us[k * NU + 1]) *same = 0;
    }
    double ns = (seconds() - t0) * 1e9 / (done > 0 ? done : 1);
    if (best < 0 || ns < best) best = ns;
  }
  return best;
}

int main(void) {
  int32_t n, substeps, reps;
  double Ts, p[NP], x[NX], d[ND] = {0};
  if (!read_all(&n, sizeof n, 1) || !read_all(&substeps, sizeof substeps, 1) ||
      !read_all(&reps, sizeof reps, 1) || !read_all(&Ts, sizeof Ts, 1) ||
      !read_all(p, sizeof(double), NP) || !read_all(x, sizeof(double), NX) || n < 1 ||
      substeps < 1 || reps < 0)
    return 2;
  double *ref = malloc(sizeof(double) * (size_t)n * NREF);
  double *xs = malloc(sizeof(double) * (size_t)(n + 1) * NX);
  double *us = malloc(sizeof(double) * (size_t)n * NU);
  double *est = malloc(sizeof(double) * (size_t)(n + 1) * 2);
  sbr_real *ys = malloc(sizeof(sbr_real) * (size_t)n * NX);
  sbr_real *refs = malloc(sizeof(sbr_real) * (size_t)n * NREF);
  void *state = malloc(sbr_esmc_state_size());
  if (!ref || !xs || !us || !est || !ys || !refs || !state) return 3;
  if (!read_all(ref, sizeof(double), (size_t)n * NREF)) return 2;
  for (int32_t i = 0; i < n * NREF; ++i) refs[i] = (sbr_real)ref[i];

  sbr_real e[2], u[NU];
  sbr_esmc_init_default(state);
  sbr_esmc_estimate(state, e);
  for (int i = 0; i < NX; ++i) xs[i] = x[i];
  est[0] = (double)e[0];
  est[1] = (double)e[1];
  const double half_pi = acos(0.0), h = Ts / substeps;
  int32_t done = 0;
  for (int32_t k = 0; k < n; ++k) {
    double ud[NU], xn[NX];
    for (int i = 0; i < NX; ++i) ys[k * NX + i] = (sbr_real)x[i];
    if (sbr_esmc_step(state, ys + k * NX, refs + k * NREF, u) != SBR_ESMC_OK) break;
    ud[0] = (double)u[0];
    ud[1] = (double)u[1];
    for (int s = 0; s < substeps; ++s) {
      const double *arg[5] = {x, ud, p, d, &h};
      double *res[1] = {xn};
      sbr_paper_rk4_step(arg, res, 0, 0, 0);
      for (int i = 0; i < NX; ++i) x[i] = xn[i];
    }
    int ok = fabs(x[0]) < half_pi;
    for (int i = 0; i < NX; ++i) ok = ok && isfinite(x[i]);
    if (!ok) break;
    sbr_esmc_estimate(state, e);
    for (int i = 0; i < NX; ++i) xs[(k + 1) * NX + i] = x[i];
    us[k * NU] = ud[0];
    us[k * NU + 1] = ud[1];
    est[(k + 1) * 2] = (double)e[0];
    est[(k + 1) * 2 + 1] = (double)e[1];
    done = k + 1;
  }

  int same, same_ftz;
  double ns = replay(state, reps, done, ys, refs, us, &same), ns_ftz = -1.0;
  int32_t ftz_same_u = -1;
  if (HAVE_FTZ && reps > 0) {
    flush_subnormals(1);
    ns_ftz = replay(state, reps, done, ys, refs, us, &same_ftz);
    flush_subnormals(0);
    ftz_same_u = same_ftz;
  }
  if (reps > 0 && !same) return 4; /* a replay must repeat the closed loop exactly */
  int32_t state_size = (int32_t)sbr_esmc_state_size();
  fwrite(&state_size, sizeof state_size, 1, stdout);
  fwrite(&done, sizeof done, 1, stdout);
  fwrite(xs, sizeof(double), (size_t)(done + 1) * NX, stdout);
  fwrite(us, sizeof(double), (size_t)done * NU, stdout);
  fwrite(est, sizeof(double), (size_t)(done + 1) * 2, stdout);
  fwrite(&ns, sizeof ns, 1, stdout);
  fwrite(&ns_ftz, sizeof ns_ftz, 1, stdout);
  fwrite(&ftz_same_u, sizeof ftz_same_u, 1, stdout);
  free(ref);
  free(xs);
  free(us);
  free(est);
  free(ys);
  free(refs);
  free(state);
  return 0;
}
