/* numpy's summation order, so that a C sum equals numpy's ``np.sum(x, axis=-1)`` over a contiguous
 * row bit for bit (the reduction's identity 0.0 plus numpy's pairwise_sum for rows up to 128 elements: a plain sequential sum below 8
 * elements, otherwise eight running sums combined as a tree, then the remainder). The tests compare
 * every use against numpy itself, so a numpy that changed its order would fail them, not drift. */
#ifndef EXO_NUMPY_SUM_H
#define EXO_NUMPY_SUM_H

static inline double numpy_row_sum(const double* a, int n) {
  if (n < 8) {
    double res = 0.0;
    for (int i = 0; i < n; i++) res += a[i];
    return res;
  }
  double r[8];
  for (int j = 0; j < 8; j++) r[j] = a[j];
  int m = n - n % 8;
  for (int i = 8; i < m; i += 8)
    for (int j = 0; j < 8; j++) r[j] += a[i + j];
  double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
  for (int i = m; i < n; i++) res += a[i];
  return 0.0 + res; /* numpy adds the row's sum to its identity: -0.0 sums to +0.0 */
}

#endif
