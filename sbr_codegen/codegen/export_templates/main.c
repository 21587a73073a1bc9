/* Example: the controller on a stream of measurements (a host program, not firmware).
 *
 * Reads one CSV line per controller period from stdin: the six measured states y in
 * STATE order (theta_p, theta_p_dot, x_wm, x_wm_dot, delta, delta_dot), optionally
 * followed by the six reference values (theta_d, theta_d_dot, theta_d_ddot, delta_d,
 * delta_d_dot, delta_d_ddot; zero if absent). A first line that starts with a letter is a
 * header, lines starting with '#' are comments. Prints "v_theta,v_delta" per line.
 * Exit status: 0, 1 if a step reported a non-finite value, 2 for a malformed line.
 *
 *   printf '1e-4,0,0,0,0,0\n2e-4,0,0,0,0,0\n' | ./example
 */
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>

#include "sbr_esmc.h"

enum { MAX_FIELDS = SBR_ESMC_NX + SBR_ESMC_NREF };

/* Parse up to MAX_FIELDS comma-separated numbers; returns how many, or -1 if malformed. */
static int parse_line(const char *line, double *out) {
  int n = 0;
  const char *p = line;
  for (;;) {
    char *end;
    double value = strtod(p, &end);
    if (end == p || n == MAX_FIELDS) return -1;
    out[n++] = value;
    while (*end == ' ' || *end == '\t') ++end;
    if (*end == ',') {
      p = end + 1;
      continue;
    }
    return (*end == '\0' || *end == '\n' || *end == '\r') ? n : -1;
  }
}

int main(void) {
  static sbr_real state[SBR_ESMC_STATE_REALS]; /* no malloc: a static buffer */
  char line[1024];
  long lineno = 0;
  int status = 0;
  sbr_esmc_init_default(state);
  while (fgets(line, sizeof line, stdin)) {
    double fields[MAX_FIELDS];
    sbr_real y[SBR_ESMC_NX], ref[SBR_ESMC_NREF], u[SBR_ESMC_NU];
    ++lineno;
    if (line[0] == '#' || line[0] == '\n' || (lineno == 1 && isalpha((unsigned char)line[0])))
      continue;
    int n = parse_line(line, fields);
    if (n != SBR_ESMC_NX && n != MAX_FIELDS) {
      fprintf(stderr, "example: line %ld: expected %d or %d comma-separated numbers\n", lineno,
              SBR_ESMC_NX, MAX_FIELDS);
      return 2;
    }
    for (int i = 0; i < SBR_ESMC_NX; ++i) y[i] = (sbr_real)fields[i];
    for (int i = 0; i < SBR_ESMC_NREF; ++i)
      ref[i] = n == MAX_FIELDS ? (sbr_real)fields[SBR_ESMC_NX + i] : 0;
    int rc = sbr_esmc_step(state, y, ref, u);
    if (rc != SBR_ESMC_OK) {
      fprintf(stderr, "example: line %ld: step returned %d (non-finite value), u = 0\n",
              lineno, rc);
      status = 1;
    }
    printf("%.*g,%.*g\n", SBR_ESMC_REAL_DIGITS, (double)u[0], SBR_ESMC_REAL_DIGITS,
           (double)u[1]);
  }
  return status;
}
