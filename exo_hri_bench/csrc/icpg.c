/* ICPG.rollout in C: eq. (2) of the paper for n steps with E_eff held (exo_hri_bench/icpg/cpg.py).
 *
 * The one implementation of the rollout; its Python statement from eq. (2)'s per-term functions is
 * the tests' oracle (tests/oracle/icpg.py, compared at 1e-9 in tests/test_cpg.py). sin and log come
 * from the C library, no fused multiply-add.
 */
#include <math.h>
#include "reflect.h"

#include "numpy_sum.h"

/* parameter vector, order of ICPG._native_params */
enum {
  P_DT, P_OMEGA_SS, P_AMPLITUDE_SS, P_GAMMA_OMEGA, P_GAMMA_RHO, P_PSI_OMEGA, P_PSI_RHO, P_K_OMEGA, P_K_RHO,
  P_OMEGA_THRESHOLD, P_OMEGA_MAX, P_RHO_THRESHOLD, P_RHO_MAX, P_COUPLING, P_GUARD_MARGIN, P_LOG_FLOOR,
  P_COUNT
};
/* state vector: omega, omega_dot, rho, rho_dot, omega_ddot, phase[4] */
enum { S_OMEGA, S_OMEGA_DOT, S_RHO, S_RHO_DOT, S_OMEGA_DDOT, S_PHASE };

int exo_icpg_param_count(void) { return P_COUNT; }

/* Python's max(a, b) and min(a, b): the second argument only when strictly beyond the first */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* cpg._project */
static void project(double* x, double* x_dot, double upper) {
  if (*x > upper) {
    *x = upper, *x_dot = py_min(*x_dot, 0.0);
  } else if (*x < 0.0) {
    *x = 0.0, *x_dot = py_max(*x_dot, 0.0);
  }
}

void exo_icpg_rollout(const double* p, int n_pairs, const int* pair_i, const int* pair_j, const double* pair_off,
                      double* s, double e_eff, int n, double* out_w, double* out_wdd, double* out_r,
                      double* out_phase) {
  double dt = p[P_DT];
  double w_up = p[P_OMEGA_MAX] - p[P_GUARD_MARGIN], r_up = p[P_RHO_MAX] - p[P_GUARD_MARGIN];
  double gw = p[P_GAMMA_OMEGA], gr = p[P_GAMMA_RHO], gw4 = 0.25 * p[P_GAMMA_OMEGA], gr4 = 0.25 * p[P_GAMMA_RHO];
  double w_target = p[P_OMEGA_SS] + p[P_PSI_OMEGA] * e_eff, r_target = p[P_AMPLITUDE_SS] + p[P_PSI_RHO] * e_eff;
  double w_th = p[P_OMEGA_THRESHOLD], r_th = p[P_RHO_THRESHOLD];
  double w_span = p[P_OMEGA_MAX] - p[P_OMEGA_THRESHOLD], r_span = p[P_RHO_MAX] - p[P_RHO_THRESHOLD];
  double omega = s[S_OMEGA], omega_dot = s[S_OMEGA_DOT], rho = s[S_RHO], rho_dot = s[S_RHO_DOT];
  double w_dd = s[S_OMEGA_DDOT], phase[4], rate[4];
  for (int j = 0; j < 4; j++) phase[j] = s[S_PHASE + j];
  for (int k = 0; k < n; k++) {
    w_dd = gw * (gw4 * (w_target - omega) - omega_dot);
    if (omega > w_th) w_dd += p[P_K_OMEGA] * log(py_max((p[P_OMEGA_MAX] - omega) / w_span, p[P_LOG_FLOOR]));
    double r_dd = gr * (gr4 * (r_target - rho) - rho_dot);
    if (rho > r_th) r_dd += p[P_K_RHO] * log(py_max((p[P_RHO_MAX] - rho) / r_span, p[P_LOG_FLOOR]));
    omega_dot += dt * w_dd;
    rho_dot += dt * r_dd;
    omega += dt * omega_dot;
    rho += dt * rho_dot;
    if (omega > w_up || omega < 0.0) project(&omega, &omega_dot, w_up);
    if (rho > r_up || rho < 0.0) project(&rho, &rho_dot, r_up);
    for (int j = 0; j < 4; j++) rate[j] = omega;
    for (int q = 0; q < n_pairs; q++) {
      double c = p[P_COUPLING] * sin(phase[pair_i[q]] - phase[pair_j[q]] - pair_off[q]);
      rate[pair_i[q]] += c;
      rate[pair_j[q]] -= c;
    }
    for (int j = 0; j < 4; j++) phase[j] = phase[j] + dt * rate[j];
    out_w[k] = omega, out_wdd[k] = w_dd, out_r[k] = rho;
    for (int j = 0; j < 4; j++) out_phase[4 * k + j] = phase[j];
  }
  s[S_OMEGA] = omega, s[S_OMEGA_DOT] = omega_dot, s[S_RHO] = rho, s[S_RHO_DOT] = rho_dot, s[S_OMEGA_DDOT] = w_dd;
  for (int j = 0; j < 4; j++) s[S_PHASE + j] = phase[j];
}

/* ICPG.joint_references for a block (eq. 4): q[k, j] = xi[j] + rho[k] * sum_h (a[j, h] cos(h phi) +
 * b[j, h] sin(h phi)), phi = phase[k, j], h = 1..n_harm, the harmonics by cpg.harmonics' angle-addition
 * recurrence and summed in numpy's order (numpy_sum.h), so that it equals the numpy expression bit
 * for bit (tests/test_cpg.py); n_harm <= 128. */
void exo_fourier_references(int n, int n_joints, int n_harm, const double* phase, const double* rho,
                            const double* a, const double* b, const double* xi, double* out) {
  double terms[128];
  for (int k = 0; k < n; k++) {
    for (int j = 0; j < n_joints; j++) {
      double phi = phase[n_joints * k + j], c1 = cos(phi), s1 = sin(phi), c = c1, s = s1;
      for (int h = 0; h < n_harm; h++) {
        if (h > 0) {
          double cp = c, sp = s;
          c = cp * c1 - sp * s1;
          s = sp * c1 + cp * s1;
        }
        terms[h] = a[n_harm * j + h] * c + b[n_harm * j + h] * s;
      }
      out[n_joints * k + j] = xi[j] + rho[k] * numpy_row_sum(terms, n_harm);
    }
  }
}

/* ICPG._rollout_native's one call: the rollout, then (``references``) the joint references of its
 * phases — the two functions above with their arguments in a block laid out by cpg._IcpgBlock. */
typedef struct {
  const double* p;
  int n_pairs;
  const int *pair_i, *pair_j;
  const double* pair_off;
  double *s, *out_w, *out_wdd, *out_r, *out_phase;
  int n_joints, n_harm;
  const double *a, *b, *xi;
  double* refs;
} IcpgBlock;

/* The struct's layout for Python (reflect.h). */
const exo_field EXO_ICPG_FIELDS[] = {
    EXO_FIELD(IcpgBlock, p, 'D', 0),
    EXO_FIELD(IcpgBlock, n_pairs, 'i', 0),
    EXO_FIELD(IcpgBlock, pair_i, 'I', 0),
    EXO_FIELD(IcpgBlock, pair_j, 'I', 0),
    EXO_FIELD(IcpgBlock, pair_off, 'D', 0),
    EXO_FIELD(IcpgBlock, s, 'D', 0),
    EXO_FIELD(IcpgBlock, out_w, 'D', 0),
    EXO_FIELD(IcpgBlock, out_wdd, 'D', 0),
    EXO_FIELD(IcpgBlock, out_r, 'D', 0),
    EXO_FIELD(IcpgBlock, out_phase, 'D', 0),
    EXO_FIELD(IcpgBlock, n_joints, 'i', 0),
    EXO_FIELD(IcpgBlock, n_harm, 'i', 0),
    EXO_FIELD(IcpgBlock, a, 'D', 0),
    EXO_FIELD(IcpgBlock, b, 'D', 0),
    EXO_FIELD(IcpgBlock, xi, 'D', 0),
    EXO_FIELD(IcpgBlock, refs, 'D', 0)
};
const exo_struct EXO_ICPG_STRUCT = {"icpg", EXO_ICPG_FIELDS, (int)(sizeof(EXO_ICPG_FIELDS) / sizeof(EXO_ICPG_FIELDS[0])), (int)sizeof(IcpgBlock)};

void exo_icpg_block(const IcpgBlock* k, double e_eff, int n, int references) {
  exo_icpg_rollout(k->p, k->n_pairs, k->pair_i, k->pair_j, k->pair_off, k->s, e_eff, n, k->out_w, k->out_wdd,
                   k->out_r, k->out_phase);
  if (references)
    exo_fourier_references(n, k->n_joints, k->n_harm, k->out_phase, k->out_r, k->a, k->b, k->xi, k->refs);
}
