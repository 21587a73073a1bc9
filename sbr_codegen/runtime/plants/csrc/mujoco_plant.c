/* The MuJoCo twin as a plant of the rollout (hand-written runtime, not generated).
 *
 * A model (sbr_mj_model) is compiled once from the MJCF text runtime/plants/mjcf.py
 * writes from p; each run owns a context (sbr_mj_run: its own mjData), so runs on threads
 * share only the read-only mjModel. sbr_mj_step / sbr_mj_reset have the sbr_plant
 * signatures of runtime/csrc/rollout.c.
 *
 * Measurements: the paper's six states from MuJoCo's state, Eqs 20-22 (frame: x forward,
 * y left, z up; a = the body's y axis, the axle; f = a x z, the heading):
 *   theta_p     = atan2(z_b . f, z_b . z)      pitch of the body axis z_b, top forward > 0
 *   theta_p_dot = omega . a                    omega the body's angular velocity (world)
 *   x_wm        = R ((q_L + q_R)/2 + theta_p) - offset   Eq 20: the mean wheel travel,
 *                 x_W = R theta_W (Eqs 14-15), theta_W = hinge angle + pitch (the wheel's
 *                 turn about the axle); the encoders are zeroed at the start (offset)
 *   x_wm_dot    = R ((q_L_dot + q_R_dot)/2 + theta_p_dot)
 *   delta       = -(heading angle of f about z), unwrapped: the paper's sign (Eq 21:
 *                 tan(delta) = (x_WL - x_WR)/D, so delta grows when the left wheel runs
 *                 ahead, a turn to the right, clockwise seen from above)
 *   delta_dot   = -omega . z
 * Inputs: wheel voltages v_l = (v_theta + v_delta)/2, v_r = (v_theta - v_delta)/2
 * (Eqs 50-51) on the two motors; disturbances f_dp at the body's COG, f_dl, f_dr at the
 * wheel centres, horizontal along the heading. A step whose state goes bad (MuJoCo then
 * resets its data and warns) returns 1, which the rollout counts as a fall.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "sbr_paper.h" /* generated: dimensions and indices */

enum {
  NX = SBR_PAPER_NX,
  X_TH = SBR_PAPER_X_theta_p,
  X_THD = SBR_PAPER_X_theta_p_dot,
  X_X = SBR_PAPER_X_x_wm,
  X_XD = SBR_PAPER_X_x_wm_dot,
  X_DE = SBR_PAPER_X_delta,
  X_DED = SBR_PAPER_X_delta_dot,
  D_DP = SBR_PAPER_D_f_dp,
  D_DL = SBR_PAPER_D_f_dl,
  D_DR = SBR_PAPER_D_f_dr
};
static const double PI = 3.14159265358979323846;

typedef struct {
  mjModel *m;
  int body, wheel[2];       /* body ids: the chassis+rider body, the left and right wheel */
  int qroot, vroot;         /* free joint: qpos (x y z, quat), qvel (lin world, ang local) */
  int qhinge[2], vhinge[2]; /* the wheel hinges */
  int nsub;                 /* MuJoCo steps per controller period */
  double R, D;              /* wheel radius, track width (read off the model) */
  double z_rest;            /* axle height at rest on the soft floor */
} sbr_mj_model;

typedef struct {
  const sbr_mj_model *mm;
  mjData *d;
  double offset; /* x_wm's encoder zero */
  double delta;  /* the last measured yaw (unwrapping) */
} sbr_mj_run;

static void quiet(const char *msg) { (void)msg; } /* warnings are counted in mjData */

static int bad_count(const mjData *d) {
  return d->warning[mjWARN_BADQPOS].number + d->warning[mjWARN_BADQVEL].number +
         d->warning[mjWARN_BADQACC].number;
}

static void cross(const double a[3], const double b[3], double c[3]) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

/* The body's orientation (from qpos: after mj_step, xmat is still the previous step's),
 * its axle a, heading f (unit, horizontal) and axis z_b in world coordinates. */
static void frames(const mjData *d, const sbr_mj_model *mm, double xm[9], double a[3],
                   double f[3], double zb[3]) {
  static const double up[3] = {0, 0, 1};
  mju_quat2Mat(xm, d->qpos + mm->qroot + 3); /* row-major: column j is body axis j */
  for (int i = 0; i < 3; ++i) {
    a[i] = xm[3 * i + 1];
    zb[i] = xm[3 * i + 2];
  }
  cross(a, up, f);
  double n = sqrt(f[0] * f[0] + f[1] * f[1]);
  f[0] /= n;
  f[1] /= n;
  f[2] = 0;
}

static void measure(sbr_mj_run *r, double *x) {
  const sbr_mj_model *mm = r->mm;
  const mjData *d = r->d;
  double xm[9], a[3], f[3], zb[3], w[3];
  frames(d, mm, xm, a, f, zb);
  mju_mulMatVec3(w, xm, d->qvel + mm->vroot + 3); /* local -> world */
  double th = atan2(zb[0] * f[0] + zb[1] * f[1], zb[2]);
  double thd = w[0] * a[0] + w[1] * a[1] + w[2] * a[2];
  double q = 0.5 * (d->qpos[mm->qhinge[0]] + d->qpos[mm->qhinge[1]]);
  double qd = 0.5 * (d->qvel[mm->vhinge[0]] + d->qvel[mm->vhinge[1]]);
  double turn = -atan2(f[1], f[0]) - r->delta; /* unwrap to the nearest turn */
  turn -= 2 * PI * floor((turn + PI) / (2 * PI));
  r->delta += turn;
  x[X_TH] = th;
  x[X_THD] = thd;
  x[X_X] = mm->R * (q + th) - r->offset;
  x[X_XD] = mm->R * (qd + thd);
  x[X_DE] = r->delta;
  x[X_DED] = -w[2];
}

/* Put the robot at the six states x0 on the floor, rolling without slip. */
static void place(sbr_mj_run *r, const double *x0, double z) {
  const sbr_mj_model *mm = r->mm;
  mjData *d = r->d;
  mj_resetData(mm->m, d);
  double psi = -x0[X_DE], th = x0[X_TH], qz[4], qy[4], *quat = d->qpos + mm->qroot + 3;
  double c = cos(psi), s = sin(psi);
  qz[0] = cos(psi / 2), qz[1] = 0, qz[2] = 0, qz[3] = sin(psi / 2);
  qy[0] = cos(th / 2), qy[1] = 0, qy[2] = sin(th / 2), qy[3] = 0;
  mju_mulQuat(quat, qz, qy); /* heading, then pitch about the axle */
  d->qpos[mm->qroot + 0] = 0;
  d->qpos[mm->qroot + 1] = 0;
  d->qpos[mm->qroot + 2] = z;
  /* Rolling without slip on the soft floor: MuJoCo's contact point sits half the
   * penetration inside the wheel, so the wheel rolls on R_eff = R - pen/2 while the
   * encoders count R per radian (Eqs 14-15): ground speed = x_wm_dot R_eff / R. */
  double R_eff = mm->R - 0.5 * (mm->R - z), ground = R_eff / mm->R;
  double v = x0[X_XD] * ground, psid = -x0[X_DED], w[3] = {-s * x0[X_THD], c * x0[X_THD], psid};
  d->qvel[mm->vroot + 0] = c * v; /* the axle moves along the heading (1, 0, 0) rotated */
  d->qvel[mm->vroot + 1] = s * v;
  d->qvel[mm->vroot + 2] = 0;
  double mat[9];
  mju_quat2Mat(mat, quat);
  mju_mulMatTVec3(d->qvel + mm->vroot + 3, mat, w); /* world -> local */
  for (int i = 0; i < 2; ++i) /* left wheel (i = 0) runs ahead when delta grows */
    d->qvel[mm->vhinge[i]] = (v + (i ? -1 : 1) * 0.5 * mm->D * x0[X_DED]) / R_eff -
                             x0[X_THD];
  r->offset = mm->R * th - x0[X_X];
  r->delta = x0[X_DE];
  mj_forward(mm->m, d);
}

/* The axle height at which the robot, upright and at rest, neither sinks nor rises
 * (soft contact: the floor gives way by the penetration that carries the weight). */
static double rest_height(sbr_mj_model *mm) {
  sbr_mj_run r = {mm, mj_makeData(mm->m), 0, 0};
  const double zero[NX] = {0};
  double z0 = mm->R, z1 = mm->R - 1e-5, a0, a1;
  place(&r, zero, z0);
  a0 = r.d->qacc[mm->vroot + 2];
  for (int it = 0; it < 50; ++it) { /* secant on the vertical acceleration */
    place(&r, zero, z1);
    a1 = r.d->qacc[mm->vroot + 2];
    if (fabs(a1) < 1e-12 || a1 == a0) break;
    double z2 = z1 - a1 * (z1 - z0) / (a1 - a0);
    z0 = z1, a0 = a1, z1 = z2;
  }
  mj_deleteData(r.d);
  return z1;
}

/* Compile the MJCF text; NULL with the reason in err. nsub MuJoCo steps per period. */
sbr_mj_model *sbr_mj_model_new(const char *xml, int nsub, char *err, int err_size) {
  mju_user_warning = quiet;
  mjSpec *spec = mj_parseXMLString(xml, NULL, err, err_size);
  if (!spec) return NULL;
  mjModel *m = mj_compile(spec, NULL);
  if (!m) {
    strncpy(err, mjs_getError(spec), err_size - 1);
    err[err_size - 1] = 0;
    mj_deleteSpec(spec);
    return NULL;
  }
  mj_deleteSpec(spec);
  sbr_mj_model *mm = calloc(1, sizeof *mm);
  mm->m = m;
  mm->nsub = nsub;
  mm->body = mj_name2id(m, mjOBJ_BODY, "body");
  mm->wheel[0] = mj_name2id(m, mjOBJ_BODY, "wheel_left");
  mm->wheel[1] = mj_name2id(m, mjOBJ_BODY, "wheel_right");
  int root = mj_name2id(m, mjOBJ_JOINT, "root");
  mm->qroot = m->jnt_qposadr[root];
  mm->vroot = m->jnt_dofadr[root];
  const char *hinge[2] = {"hinge_left", "hinge_right"};
  for (int i = 0; i < 2; ++i) {
    int j = mj_name2id(m, mjOBJ_JOINT, hinge[i]);
    mm->qhinge[i] = m->jnt_qposadr[j];
    mm->vhinge[i] = m->jnt_dofadr[j];
  }
  mm->R = m->geom_size[3 * mj_name2id(m, mjOBJ_GEOM, "wheel_left")];
  mm->D = 2 * m->body_pos[3 * mm->wheel[0] + 1];
  mm->z_rest = rest_height(mm);
  return mm;
}

void sbr_mj_model_free(sbr_mj_model *mm) {
  if (!mm) return;
  mj_deleteModel(mm->m);
  free(mm);
}

double sbr_mj_rest_height(const sbr_mj_model *mm) { return mm->z_rest; }

sbr_mj_run *sbr_mj_run_new(const sbr_mj_model *mm) {
  sbr_mj_run *r = calloc(1, sizeof *r);
  r->mm = mm;
  r->d = mj_makeData(mm->m);
  return r;
}

void sbr_mj_run_free(sbr_mj_run *r) {
  if (!r) return;
  mj_deleteData(r->d);
  free(r);
}

/* The sbr_plant reset: the robot at x0, resting on the floor; x its measured states. */
int sbr_mj_reset(void *ctx, const double *x0, double *x) {
  sbr_mj_run *r = ctx;
  place(r, x0, r->mm->z_rest);
  measure(r, x);
  return bad_count(r->d) != 0;
}

/* The measured states' time derivative at the placed state x with voltages u held:
 * (theta_p_dot, theta_p_ddot, x_wm_dot, x_wm_ddot, delta_dot, delta_ddot) from MuJoCo's
 * accelerations (mj_forward: the contact forces solved at this state). With a = the axle
 * and omega, alpha the body's angular velocity and acceleration (world), theta_p_ddot =
 * alpha . a (omega . (omega x a) = 0), x_wm_ddot = R (mean hinge acceleration +
 * theta_p_ddot), delta_ddot = -alpha . z. */
void sbr_mj_derivative(void *ctx, const double *x, const double *u, double *xdot) {
  sbr_mj_run *r = ctx;
  const sbr_mj_model *mm = r->mm;
  mjData *d = r->d;
  place(r, x, mm->z_rest);
  d->ctrl[0] = 0.5 * (u[0] + u[1]); /* Eqs 50-51 */
  d->ctrl[1] = 0.5 * (u[0] - u[1]);
  mj_forward(mm->m, d);
  double xm[9], a[3], f[3], zb[3], alpha[3], meas[NX];
  frames(d, mm, xm, a, f, zb);
  mju_mulMatVec3(alpha, xm, d->qacc + mm->vroot + 3);
  measure(r, meas);
  double thdd = alpha[0] * a[0] + alpha[1] * a[1] + alpha[2] * a[2];
  double qdd = 0.5 * (d->qacc[mm->vhinge[0]] + d->qacc[mm->vhinge[1]]);
  xdot[X_TH] = meas[X_THD];
  xdot[X_THD] = thdd;
  xdot[X_X] = meas[X_XD];
  xdot[X_XD] = mm->R * (qdd + thdd);
  xdot[X_DE] = meas[X_DED];
  xdot[X_DED] = -alpha[2];
}

/* Kinetic + gravitational energy of the run's state now [J]. */
double sbr_mj_energy(void *ctx) {
  sbr_mj_run *r = ctx;
  mj_forward(r->mm->m, r->d);
  mj_energyPos(r->mm->m, r->d);
  mj_energyVel(r->mm->m, r->d);
  return r->d->energy[0] + r->d->energy[1];
}

/* The sbr_plant step: nsub MuJoCo steps with the voltages u and disturbances d held; x
 * (the last measurement) is not read: MuJoCo's state is the truth. */
int sbr_mj_step(void *ctx, const double *x, const double *u, const double *dist, double Ts,
                double *x_next) {
  (void)x;
  (void)Ts; /* nsub x the model's timestep (checked when the run is prepared) */
  sbr_mj_run *r = ctx;
  const sbr_mj_model *mm = r->mm;
  mjData *d = r->d;
  d->ctrl[0] = 0.5 * (u[0] + u[1]); /* v_l, Eq 50 */
  d->ctrl[1] = 0.5 * (u[0] - u[1]); /* v_r, Eq 51 */
  int before = bad_count(d);
  for (int s = 0; s < mm->nsub; ++s) {
    double xm[9], a[3], f[3], zb[3];
    frames(d, mm, xm, a, f, zb);
    const int ids[3] = {mm->body, mm->wheel[0], mm->wheel[1]};
    const double force[3] = {dist[D_DP], dist[D_DL], dist[D_DR]};
    for (int i = 0; i < 3; ++i) {
      double *xf = d->xfrc_applied + 6 * ids[i];
      xf[0] = force[i] * f[0];
      xf[1] = force[i] * f[1];
    }
    mj_step(mm->m, d);
  }
  measure(r, x_next);
  return bad_count(d) != before;
}

/* The six states of a run as measured now (after a reset or a step). */
void sbr_mj_measure(void *ctx, double *x) { measure(ctx, x); }

/* The run's mjData (for studies that read more of MuJoCo's state, e.g. the energy). */
mjData *sbr_mj_data(void *ctx) { return ((sbr_mj_run *)ctx)->d; }

const mjModel *sbr_mj_mjmodel(const sbr_mj_model *mm) { return mm->m; }
