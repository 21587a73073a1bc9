/* Standalone harness: proves generated/sbr_paper.c builds and runs without CasADi.
 * Reads x(6) u(2) p(14) d(3) ref(6) gains(4) from stdin, prints x_dot(6) and the
 * six outputs of smc(x, ref, p, gains), one %.17g per line. */
#include <stdio.h>
#include "sbr_paper.h"

int main(void) {
  double x[6], u[2], p[14], d[3], ref[6], gains[4], xdot[6], smc_out[6];
  double *groups[] = {x, u, p, d, ref, gains};
  int sizes[] = {6, 2, 14, 3, 6, 4};
  for (int g = 0; g < 6; ++g)
    for (int i = 0; i < sizes[g]; ++i)
      if (scanf("%lf", &groups[g][i]) != 1) return 2;
  const double *arg_dyn[4] = {x, u, p, d};
  double *res_dyn[1] = {xdot};
  if (sbr_paper_dynamics(arg_dyn, res_dyn, 0, 0, 0)) return 3;
  const double *arg_smc[4] = {x, ref, p, gains};
  double *res_smc[6];
  for (int i = 0; i < 6; ++i) res_smc[i] = &smc_out[i];
  if (sbr_paper_smc(arg_smc, res_smc, 0, 0, 0)) return 4;
  for (int i = 0; i < 6; ++i) printf("%.17g\n", xdot[i]);
  for (int i = 0; i < 6; ++i) printf("%.17g\n", smc_out[i]);
  return 0;
}
