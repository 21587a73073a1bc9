/* Standalone harness: proves generated/sbr_paper.c builds and runs without CasADi.
 * Reads x u p d ref gains (sizes from the generated header) from stdin, prints x_dot and
 * the six outputs of smc(x, ref, p, gains), one %.17g per line. */
#include <stdio.h>
#include "sbr_paper.h"

int main(void) {
  double x[SBR_PAPER_NX], u[SBR_PAPER_NU], p[SBR_PAPER_NP], d[SBR_PAPER_ND];
  double ref[SBR_PAPER_NREF], gains[SBR_PAPER_NGAINS], xdot[SBR_PAPER_NX], smc_out[6];
  double *groups[] = {x, u, p, d, ref, gains};
  int sizes[] = {SBR_PAPER_NX, SBR_PAPER_NU, SBR_PAPER_NP, SBR_PAPER_ND, SBR_PAPER_NREF,
                 SBR_PAPER_NGAINS};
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
  for (int i = 0; i < SBR_PAPER_NX; ++i) printf("%.17g\n", xdot[i]);
  for (int i = 0; i < 6; ++i) printf("%.17g\n", smc_out[i]);
  return 0;
}
