/* SensorModel.measure in C (exo_hri_bench/estimation/sensors.py), on the block's standard normals drawn in Python
 * from the episode's generator: reading = true + sigma * z (written over z), the torque gain error,
 * then encoder quantization round(x / step) * step on the four angles (rint: half to even, as numpy's
 * round). The numpy statement is the tests' oracle (tests/oracle/sensors.py: the same operations in
 * the same order, compared bit for bit in tests/test_estimator.py). */
#include <math.h>

/* true_values, z: (n, width); sigma: (width); z becomes the readings */
void exo_measure(int n, int width, const double* true_values, const double* sigma, double gain_error,
                 double step, double* z) {
  for (int k = 0; k < n; k++) {
    const double* t = true_values + width * k;
    double* o = z + width * k;
    for (int c = 0; c < width; c++) o[c] = sigma[c] * o[c] + t[c];
    if (gain_error != 0.0)
      for (int c = 4; c < 8 && c < width; c++) o[c] = o[c] + gain_error * t[c];
    if (step != 0.0)
      for (int c = 0; c < 4 && c < width; c++) o[c] = rint(o[c] / step) * step;
  }
}
