/* InverseDynamicsEstimator.update_block in C (exo_hri_bench/estimation/inverse_dynamics.py): the block's checks and
 * Kalman differentiators (exo_estimator_filter), and, from Pinocchio's batched RNEA, the interaction
 * torque, the joint velocity and the streamed energy per joint (exo_estimator_energy). The one
 * implementation; its numpy statement is the tests' oracle (tests/oracle/estimator.py: the same
 * operations in the same order, compiled without fused multiply-add, compared bit for bit in
 * tests/test_estimator.py). */

#include <math.h>
#include "reflect.h"

enum { JOINTS = 4 };

/* A block's arguments, laid out by inverse_dynamics.py's _EstimatorBlock (set once per block length, but
 * ``t``, ``values`` and ``t_last``, set per call).
 * rnea: (nv, n) column-major (Pinocchio's output); dof: each channel's DOF, the joints' first; y: (n, n_y)
 * filter output rows whose columns ``torque_col`` .. +3 hold damping * qdot - tau_motor and the next four qdot;
 * gaps (n) the sample spacings; last_power and energy (4 each) carried in and out; tau, vel,
 * energy_out (n, 4). The filter's: see exo_estimator_filter. */
typedef struct {
  int n, width, first, channels, nv, floating, n_y, torque_col;
  const double *t, *values;
  double t_last, timeout;
  const double *coef, *damping, *rnea;
  const int *meas, *dof;
  double *x, *y, *gaps, *last_power, *energy, *tau, *vel, *energy_out;
} EstimatorBlock;

/* The struct's layout for Python (reflect.h). */
const exo_field EXO_ESTIMATOR_FIELDS[] = {
    EXO_FIELD(EstimatorBlock, n, 'i', 0),
    EXO_FIELD(EstimatorBlock, width, 'i', 0),
    EXO_FIELD(EstimatorBlock, first, 'i', 0),
    EXO_FIELD(EstimatorBlock, channels, 'i', 0),
    EXO_FIELD(EstimatorBlock, nv, 'i', 0),
    EXO_FIELD(EstimatorBlock, floating, 'i', 0),
    EXO_FIELD(EstimatorBlock, n_y, 'i', 0),
    EXO_FIELD(EstimatorBlock, torque_col, 'i', 0),
    EXO_FIELD(EstimatorBlock, t, 'p', 0),
    EXO_FIELD(EstimatorBlock, values, 'p', 0),
    EXO_FIELD(EstimatorBlock, t_last, 'd', 0),
    EXO_FIELD(EstimatorBlock, timeout, 'd', 0),
    EXO_FIELD(EstimatorBlock, coef, 'D', 0),
    EXO_FIELD(EstimatorBlock, damping, 'D', 0),
    EXO_FIELD(EstimatorBlock, rnea, 'D', 0),
    EXO_FIELD(EstimatorBlock, meas, 'I', 0),
    EXO_FIELD(EstimatorBlock, dof, 'I', 0),
    EXO_FIELD(EstimatorBlock, x, 'D', 0),
    EXO_FIELD(EstimatorBlock, y, 'D', 0),
    EXO_FIELD(EstimatorBlock, gaps, 'D', 0),
    EXO_FIELD(EstimatorBlock, last_power, 'D', 0),
    EXO_FIELD(EstimatorBlock, energy, 'D', 0),
    EXO_FIELD(EstimatorBlock, tau, 'D', 0),
    EXO_FIELD(EstimatorBlock, vel, 'D', 0),
    EXO_FIELD(EstimatorBlock, energy_out, 'D', 0)
};
const exo_struct EXO_ESTIMATOR_STRUCT = {"estimator", EXO_ESTIMATOR_FIELDS, (int)(sizeof(EXO_ESTIMATOR_FIELDS) / sizeof(EXO_ESTIMATOR_FIELDS[0])), (int)sizeof(EstimatorBlock)};

void exo_estimator_energy(const EstimatorBlock* b) {
  const int n = b->n, nv = b->nv, n_y = b->n_y, torque_col = b->torque_col;
  const double *rnea = b->rnea, *y = b->y, *gaps = b->gaps;
  const int* dof = b->dof;  /* the joint channels come first */
  double *last_power = b->last_power, *energy = b->energy, *tau = b->tau, *vel = b->vel, *energy_out = b->energy_out;
  for (int j = 0; j < JOINTS; j++) {
    double e = energy[j], prev = last_power[j];
    for (int k = 0; k < n; k++) {
      double t = rnea[nv * k + dof[j]] + y[n_y * k + torque_col + j];
      double v = y[n_y * k + torque_col + JOINTS + j];
      double p = t * v;
      e = e + (p + prev) * (0.5 * gaps[k]);
      tau[JOINTS * k + j] = t, vel[JOINTS * k + j] = v, energy_out[JOINTS * k + j] = e;
      prev = p;
    }
    energy[j] = e, last_power[j] = prev;
  }
}

/* One sample of the Kalman differentiators (the oracle's _advance, tests/oracle/estimator.py: the
 * same products and sums in the same order, so both round alike). ``coef`` is (12, channels) row-major:
 * rows 0..8 the transition T[i][j] (i*3 + j), rows 9..11 the gain; ``x`` the (3, channels) state;
 * ``meas``/``dof`` each channel's measurement column and model DOF; ``y`` one output row
 * [q | qdot | qddot | damping * qdot - tau_motor | qdot] (3 nv + 8). ``first`` starts the filter
 * (positions = measurements, rates 0). With ``floating`` the IMU's accelerations (columns 10, 11)
 * are the root's qddot. */
static void advance(int channels, const double* coef, const int* meas, const int* dof, int nv, int floating,
                    const double* damping, const double* z, int first, double* x, double* y) {
  const int C = channels;
  for (int i = 0; i < 3 * nv; i++) y[i] = 0.0;
  for (int c = 0; c < C; c++) {
    double zc = z[meas[c]], x0 = x[c], x1 = x[C + c], x2 = x[2 * C + c], n0, n1, n2;
    if (first) {
      n0 = zc, n1 = 0.0, n2 = 0.0;
    } else {
      const double* t = coef + c;
      n0 = t[0 * C] * x0 + t[1 * C] * x1 + t[2 * C] * x2 + t[9 * C] * zc;
      n1 = t[3 * C] * x0 + t[4 * C] * x1 + t[5 * C] * x2 + t[10 * C] * zc;
      n2 = t[6 * C] * x0 + t[7 * C] * x1 + t[8 * C] * x2 + t[11 * C] * zc;
    }
    x[c] = n0, x[C + c] = n1, x[2 * C + c] = n2;
    y[dof[c]] = n0, y[nv + dof[c]] = n1, y[2 * nv + dof[c]] = n2;
  }
  if (floating) y[2 * nv + 0] = z[10], y[2 * nv + 1] = z[11];
  for (int j = 0; j < JOINTS; j++) {  /* the joint channels come first, in cpg.JOINTS order */
    y[3 * nv + j] = damping[j] * x[C + j] - z[4 + j];
    y[3 * nv + JOINTS + j] = x[C + j];
  }
}

/* A block of samples: the checks first (every time and value finite; spacings gaps[k] = t[k] - t[k-1],
 * with t[-1] = ``t_last``, in (0, timeout]; ``first``: no earlier sample, gaps[0] = 0 unchecked),
 * then, only if they pass, the filter over every sample, one output row of ``y`` each. Returns 0 when
 * the block was taken, 1 when refused (state untouched; Python then finds and names the fault). */
int exo_estimator_filter(const EstimatorBlock* b) {
  const int n = b->n, width = b->width, first = b->first;
  const double *t = b->t, *values = b->values, timeout = b->timeout;
  double* gaps = b->gaps;
  int bad = 0;
  for (int i = 0; i < n * width; i++)
    if (!isfinite(values[i])) bad = 1;
  double prev = b->t_last;
  for (int k = 0; k < n; k++) {
    if (!isfinite(t[k])) bad = 1;
    if (first && k == 0) {
      gaps[k] = 0.0;
    } else {
      double g = t[k] - prev;
      gaps[k] = g;
      if (!(g > 0.0 && g <= timeout)) bad = 1;
    }
    prev = t[k];
  }
  if (bad) return 1;
  for (int k = 0; k < n; k++)
    advance(b->channels, b->coef, b->meas, b->dof, b->nv, b->floating, b->damping, values + width * k,
            first && k == 0, b->x, b->y + b->n_y * k);
  return 0;
}
