/* The end of InverseDynamicsEstimator.update_block in C (exo_hri_bench/estimator.py): from Pinocchio's
 * batched RNEA and the filter's outputs, the interaction torque, the joint velocity and the streamed
 * energy per joint for a block of samples. The numpy lines are the reference: the same operations in
 * the same order (an elementwise sum and product, then the sequential trapezoid), so both give the
 * same numbers bit for bit (tests/test_estimator.py). */

#include <math.h>

enum { JOINTS = 4 };

/* rnea: (nv, n) column-major (Pinocchio's output); y: (n, n_y) row-major filter outputs whose columns
 * ``torque_col`` .. +3 hold damping * qdot - tau_motor and the next four qdot; gaps (n) the sample
 * spacings; power and energy (4 each) carried in and out; tau, vel, energy_out (n, 4). */
void exo_estimator_energy(int n, int nv, const double* rnea, const int* dofs, const double* y, int n_y,
                          int torque_col, const double* gaps, double* last_power, double* energy,
                          double* tau, double* vel, double* energy_out) {
  for (int j = 0; j < JOINTS; j++) {
    double e = energy[j], prev = last_power[j];
    for (int k = 0; k < n; k++) {
      double t = rnea[nv * k + dofs[j]] + y[n_y * k + torque_col + j];
      double v = y[n_y * k + torque_col + JOINTS + j];
      double p = t * v;
      e = e + (p + prev) * (0.5 * gaps[k]);
      tau[JOINTS * k + j] = t, vel[JOINTS * k + j] = v, energy_out[JOINTS * k + j] = e;
      prev = p;
    }
    energy[j] = e, last_power[j] = prev;
  }
}

/* The block's checks (InverseDynamicsEstimator.update_block): every time and value finite, and the
 * spacings gaps[k] = t[k] - t[k-1] (t[-1] = ``t_last``) in (0, timeout]. Returns 0 when the block
 * passes, 1 otherwise (Python then finds and names the fault). ``gaps`` is written either way. */
int exo_estimator_check(int n, int width, const double* t, const double* values, double t_last, double timeout,
                        double* gaps) {
  int bad = 0;
  for (int i = 0; i < n * width; i++)
    if (!isfinite(values[i])) bad = 1;
  double prev = t_last;
  for (int k = 0; k < n; k++) {
    double g = t[k] - prev;
    gaps[k] = g;
    if (!isfinite(t[k]) || !(g > 0.0 && g <= timeout)) bad = 1;
    prev = t[k];
  }
  return bad;
}
