#include "cable.hpp"

#include <cmath>

namespace pneuform {

void cable_law(double e, double& s, double& ds, double& phi) {
  const double d = kCableBand;
  if (e <= 0.0) {
    s = ds = phi = 0.0;
  } else if (e >= d) {
    s = e;
    ds = 1.0;
    phi = 0.5 * e * e - 0.1 * d * d;
  } else {
    const double t = e / d, t2 = t * t;
    s = d * t2 * t * (6.0 + t * (-8.0 + 3.0 * t));
    ds = t2 * (18.0 + t * (-32.0 + 15.0 * t));
    phi = d * d * t2 * t2 * (1.5 + t * (-1.6 + 0.5 * t));
  }
}

namespace {
// d = x1 - x0, e (Green-Lagrange strain)
double strain(const double x0[3], const double x1[3], double l0, double d[3]) {
  double l2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    d[k] = x1[k] - x0[k];
    l2 += d[k] * d[k];
  }
  return 0.5 * (l2 - l0 * l0) / (l0 * l0);
}
}  // namespace

double cable_element(const double x0[3], const double x1[3], double EA, double l0, double f[6], Mat6* H) {
  double d[3];
  const double e = strain(x0, x1, l0, d);
  double s, ds, phi;
  cable_law(e, s, ds, phi);
  // W = EA l0 phi(e), de/dx1 = d / l0^2: f1 = EA s d / l0, f0 = -f1
  const double a = EA * s / l0;
  for (int k = 0; k < 3; ++k) {
    f[3 + k] = a * d[k];
    f[k] = -a * d[k];
  }
  if (H) {
    // d f1 / d x1 = EA / l0 (s I + s' d d^T / l0^2)
    const double b = EA * ds / (l0 * l0 * l0);
    Eigen::Matrix3d K;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) K(i, j) = b * d[i] * d[j] + (i == j ? a : 0.0);
    H->topLeftCorner<3, 3>() = K;
    H->bottomRightCorner<3, 3>() = K;
    H->topRightCorner<3, 3>() = -K;
    H->bottomLeftCorner<3, 3>() = -K;
  }
  return EA * l0 * phi;
}

void cable_sens(const double x0[3], const double x1[3], double EA, double l0, double dEA[6], double dl0[6]) {
  double d[3];
  const double e = strain(x0, x1, l0, d);
  double s, ds, phi;
  cable_law(e, s, ds, phi);
  // f1 = EA s(e) d / l0; de/dl0 = -(e + 1/2) 2 / l0 = -l^2 / l0^3
  const double dedl0 = -(2.0 * e + 1.0) / l0;
  const double g = EA * (ds * dedl0 / l0 - s / (l0 * l0));
  for (int k = 0; k < 3; ++k) {
    dEA[3 + k] = s * d[k] / l0;
    dEA[k] = -dEA[3 + k];
    dl0[3 + k] = g * d[k];
    dl0[k] = -dl0[3 + k];
  }
}

double cable_force(const double x0[3], const double x1[3], double EA, double l0, int* state) {
  double d[3];
  const double e = strain(x0, x1, l0, d);
  double s, ds, phi;
  cable_law(e, s, ds, phi);
  if (state) *state = e >= kCableBand ? 0 : (e > 0.0 ? 1 : 2);
  return EA * s * std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) / l0;
}

}  // namespace pneuform
