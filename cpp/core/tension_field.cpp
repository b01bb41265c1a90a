#include "tension_field.hpp"

#include <Eigen/Geometry>
#include <algorithm>

namespace pneuform {

Mat9 relaxed_hessian(const RestMetric<double>& m, const double x[3][3], double t, double c, double nu, double sreg) {
  Vec3 e[2];
  for (int k = 0; k < 3; ++k) {
    e[0][k] = x[1][k] - x[0][k];
    e[1][k] = x[2][k] - x[0][k];
  }
  const double g11 = e[0].squaredNorm(), g12 = e[0].dot(e[1]), g22 = e[1].squaredNorm();
  // the stress-free state: the tangent of the taut side (see tension_field.hpp)
  if (g11 == m.G11 && g12 == m.G12 && g22 == m.G22) return svk_hessian(m, x, t, c, nu, sreg);
  TensionInfo<double> I;
  tension_info(m, g11, g12, g22, nu, I);
  if (I.state == kTaut) return svk_hessian(m, x, t, c, nu, sreg);
  const double a[2][2] = {{m.a11, m.a12}, {m.a12, m.a22}};
  const double tA = t * m.A0;
  Mat3 K[2][2];
  if (I.state == kSlack) {
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) K[i][j] = (tA * sreg * a[i][j]) * Mat3::Identity();
    return edge_blocks_to_nodes(K);
  }
  const double Y = c * (1.0 - nu * nu);
  const double* v = I.v;
  const double* w = I.w;
  const Vec3 p = v[0] * e[0] + v[1] * e[1], q = w[0] * e[0] + w[1] * e[1];
  const Mat3 pp = p * p.transpose();
  const double beta = Y * I.E1 / I.disc;  // 2 Y E1 / (E1 - E2)
  Vec3 u[2] = {v[0] * q + w[0] * p, v[1] * q + w[1] * p};
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      K[i][j] = tA * ((Y * I.E1 * v[i] * v[j] + sreg * a[i][j]) * Mat3::Identity() + (Y * v[i] * v[j]) * pp +
                      (0.25 * beta) * u[i] * u[j].transpose());
  return edge_blocks_to_nodes(K);
}

void relaxed_principal(const RestMetric<double>& m, const double x[3][3], double c, double nu, double out[2],
                       int* state, double dir[3]) {
  Vec3 e1, e2;
  for (int k = 0; k < 3; ++k) {
    e1[k] = x[1][k] - x[0][k];
    e2[k] = x[2][k] - x[0][k];
  }
  TensionInfo<double> I;
  tension_info(m, e1.squaredNorm(), e1.dot(e2), e2.squaredNorm(), nu, I);
  if (state) *state = I.state;
  if (dir) dir[0] = dir[1] = dir[2] = 0.0;
  if (I.state == kTaut) {
    svk_principal(m, x, c, nu, out);
  } else if (I.state == kSlack) {
    out[0] = out[1] = 0.0;
  } else {
    // S = Y E1 v v^T: (1/J) F S F^T = (Y E1 / J) p p^T, p = v^1 e1 + v^2 e2 (|p|^2 = 1 + 2 E1)
    const Vec3 p = I.v[0] * e1 + I.v[1] * e2;
    const double J = e1.cross(e2).norm() / (2.0 * m.A0);
    const double Y = c * (1.0 - nu * nu);
    out[0] = J > 0.0 ? Y * I.E1 * p.squaredNorm() / J : 0.0;
    out[1] = 0.0;
    const double n = p.norm();
    if (dir && n > 0.0)
      for (int k = 0; k < 3; ++k) dir[k] = p[k] / n;
  }
}

}  // namespace pneuform
