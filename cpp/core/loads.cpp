#include "loads.hpp"

namespace pneuform {

static inline Vec3 node(const double x[3][3], int a) { return Vec3(x[a][0], x[a][1], x[a][2]); }

double volume_terms(const double x[3][3], double g[9], Mat9* H) {
  Vec3 p[3] = {node(x, 0), node(x, 1), node(x, 2)};
  for (int a = 0; a < 3; ++a) {
    Vec3 ga = p[(a + 1) % 3].cross(p[(a + 2) % 3]) / 6.0;
    for (int k = 0; k < 3; ++k) g[3 * a + k] = ga[k];
  }
  if (H) {
    H->setZero();
    for (int a = 0; a < 3; ++a) {
      int b = (a + 1) % 3, c = (a + 2) % 3;
      // d/dx_b (x_b x x_c) = -skew(x_c); d/dx_c (x_b x x_c) = skew(x_b)
      H->block<3, 3>(3 * a, 3 * b) = -skew(p[c]) / 6.0;
      H->block<3, 3>(3 * a, 3 * c) = skew(p[b]) / 6.0;
    }
  }
  return p[0].dot(p[1].cross(p[2])) / 6.0;
}

void follower_terms(const double x[3][3], double f[9], Mat9* dfdx) {
  Vec3 p[3] = {node(x, 0), node(x, 1), node(x, 2)};
  Vec3 m = (p[1] - p[0]).cross(p[2] - p[0]) / 6.0;
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < 3; ++k) f[3 * a + k] = m[k];
  if (dfdx) {
    for (int b = 0; b < 3; ++b) {
      // d m / d x_b = skew(x_{b+2} - x_{b+1})
      Mat3 D = skew(p[(b + 2) % 3] - p[(b + 1) % 3]) / 6.0;
      for (int a = 0; a < 3; ++a) dfdx->block<3, 3>(3 * a, 3 * b) = D;
    }
  }
}

double area_terms(const double x[3][3], double dA[9]) {
  Vec3 p[3] = {node(x, 0), node(x, 1), node(x, 2)};
  Vec3 m = (p[1] - p[0]).cross(p[2] - p[0]);
  double mn = m.norm();
  Vec3 n = mn > 0 ? Vec3(m / mn) : Vec3::Zero();
  for (int b = 0; b < 3; ++b) {
    Vec3 d = 0.5 * n.cross(p[(b + 2) % 3] - p[(b + 1) % 3]);
    for (int k = 0; k < 3; ++k) dA[3 * b + k] = d[k];
  }
  return 0.5 * mn;
}

}  // namespace pneuform
