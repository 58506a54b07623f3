#include "sb_linalg.h"

#include <math.h>
#include <stddef.h>

int sb_cholesky(double *L, int n) {
  for (int j = 0; j < n; ++j) {
    double d = L[(size_t)j * n + j];
    for (int k = 0; k < j; ++k) d -= L[(size_t)j * n + k] * L[(size_t)j * n + k];
    if (!(d > 0)) return j + 1;
    d = sqrt(d);
    L[(size_t)j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double v = L[(size_t)i * n + j];
      for (int k = 0; k < j; ++k) v -= L[(size_t)i * n + k] * L[(size_t)j * n + k];
      L[(size_t)i * n + j] = v / d;
    }
    for (int i = 0; i < j; ++i) L[(size_t)i * n + j] = 0.0;
  }
  return 0;
}

void sb_chol_solve(const double *L, int n, double *v) {
  for (int i = 0; i < n; ++i) {
    double t = v[i];
    for (int k = 0; k < i; ++k) t -= L[(size_t)i * n + k] * v[k];
    v[i] = t / L[(size_t)i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double t = v[i];
    for (int k = i + 1; k < n; ++k) t -= L[(size_t)k * n + i] * v[k];
    v[i] = t / L[(size_t)i * n + i];
  }
}
