#include "membrane.hpp"

namespace pneuform {

std::string core_version() {
  return "eigen " + std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
         std::to_string(EIGEN_MINOR_VERSION);
}

Mat9 svk_hessian(const RestMetric<double>& m, const double x[3][3], double t, double c, double nu, double sreg) {
  Vec3 e[2];
  for (int k = 0; k < 3; ++k) {
    e[0][k] = x[1][k] - x[0][k];
    e[1][k] = x[2][k] - x[0][k];
  }
  double S[3], W;
  svk_stress(m, e[0].squaredNorm(), e[0].dot(e[1]), e[1].squaredNorm(), c, nu, S, W);
  const double a[2][2] = {{m.a11, m.a12}, {m.a12, m.a22}};
  const double Sm[2][2] = {{S[0], S[1]}, {S[1], S[2]}};
  Vec3 h[2] = {m.a11 * e[0] + m.a12 * e[1], m.a12 * e[0] + m.a22 * e[1]};
  Mat3 Gh = h[0] * e[0].transpose() + h[1] * e[1].transpose();
  const double tA = t * m.A0;
  Mat3 K[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      K[i][j] = tA * ((Sm[i][j] + sreg * a[i][j]) * Mat3::Identity() + c * nu * h[i] * h[j].transpose() +
                      0.5 * c * (1.0 - nu) * (a[i][j] * Gh + h[j] * h[i].transpose()));
  return edge_blocks_to_nodes(K);
}

Mat9 edge_blocks_to_nodes(const Mat3 K[2][2]) {
  Mat9 H;
  H.block<3, 3>(3, 3) = K[0][0];
  H.block<3, 3>(3, 6) = K[0][1];
  H.block<3, 3>(6, 3) = K[1][0];
  H.block<3, 3>(6, 6) = K[1][1];
  H.block<3, 3>(3, 0) = -(K[0][0] + K[0][1]);
  H.block<3, 3>(6, 0) = -(K[1][0] + K[1][1]);
  H.block<3, 3>(0, 3) = -(K[0][0] + K[1][0]);
  H.block<3, 3>(0, 6) = -(K[0][1] + K[1][1]);
  H.block<3, 3>(0, 0) = K[0][0] + K[0][1] + K[1][0] + K[1][1];
  return H;
}

void svk_principal(const RestMetric<double>& m, const double x[3][3], double c, double nu, double out[2]) {
  Vec3 e1, e2;
  for (int k = 0; k < 3; ++k) {
    e1[k] = x[1][k] - x[0][k];
    e2[k] = x[2][k] - x[0][k];
  }
  double g11 = e1.squaredNorm(), g12 = e1.dot(e2), g22 = e2.squaredNorm();
  double S[3], W;
  svk_stress(m, g11, g12, g22, c, nu, S, W);
  // Nonzero eigenvalues of E S E^T (E = [e1 e2]) are those of S g; J = current / rest area.
  double M11 = S[0] * g11 + S[1] * g12, M12 = S[0] * g12 + S[1] * g22;
  double M21 = S[1] * g11 + S[2] * g12, M22 = S[1] * g12 + S[2] * g22;
  double detg = g11 * g22 - g12 * g12;
  double J = std::sqrt(std::max(detg, 0.0)) / (2.0 * m.A0);
  // eigenvalues (tr/2 +- disc); this form of disc avoids cancellation for equal eigenvalues
  double tr = M11 + M22, h = 0.5 * (M11 - M22);
  double disc = std::sqrt(std::max(h * h + M12 * M21, 0.0));
  double inv = J > 0 ? 1.0 / J : 0.0;
  out[0] = (0.5 * tr + disc) * inv;
  out[1] = (0.5 * tr - disc) * inv;
}

}  // namespace pneuform
