// St. Venant-Kirchhoff constant-strain triangle (CST) membrane, total Lagrangian, plane stress.
// Plain Eigen, no Python. SI units.
//
// The element is written frame-free: the rest shape enters only through the Gram matrix of
// the rest edge vectors E1 = X1 - X0, E2 = X2 - X0 (Gbar_ij = Ei.Ej) and its inverse a = Gbar^-1;
// the current shape through the edge vectors e1, e2. Green strain (covariant, edge basis):
// eps = (g - Gbar) / 2 with g_ij = ei.ej. Isotropic SVK energy per rest area:
//   W = c/2 [nu tr(a eps)^2 + (1 - nu) tr(a eps a eps)],  c = E / (1 - nu^2),
// contravariant 2nd Piola-Kirchhoff stress S = c [nu tr(a eps) a + (1 - nu) a eps a],
// element energy t A0 W, nodal forces f1 = t A0 (S11 e1 + S12 e2), f2 = t A0 (S12 e1 + S22 e2),
// f0 = -(f1 + f2), and the exact Hessian blocks with respect to the edge vectors
//   K_im = t A0 [S^im I + c nu h_i h_m^T + c (1 - nu)/2 (a^im Gh + h_m h_i^T)],
// where h_i = sum_j a^ij e_j and Gh = sum_l h_l e_l^T.
// The rest-shape scalar type T is templated so that the rest-vertex sensitivities are exact
// forward-mode derivatives (Dual) of the same code.
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <string>

namespace pneuform {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

std::string core_version();

// Forward-mode dual number: value and one directional derivative.
struct Dual {
  double v = 0.0, d = 0.0;
  Dual() = default;
  Dual(double v_, double d_ = 0.0) : v(v_), d(d_) {}
};
inline Dual operator+(Dual a, Dual b) { return {a.v + b.v, a.d + b.d}; }
inline Dual operator-(Dual a, Dual b) { return {a.v - b.v, a.d - b.d}; }
inline Dual operator-(Dual a) { return {-a.v, -a.d}; }
inline Dual operator*(Dual a, Dual b) { return {a.v * b.v, a.d * b.v + a.v * b.d}; }
inline Dual operator/(Dual a, Dual b) { return {a.v / b.v, (a.d * b.v - a.v * b.d) / (b.v * b.v)}; }
inline Dual sqrt(Dual a) {
  double s = std::sqrt(a.v);
  return {s, a.d / (2.0 * s)};
}
inline double value(double a) { return a; }
inline double value(Dual a) { return a.v; }

// Forward-mode dual number with N directional derivatives (the gradient w.r.t. N seeds in one
// pass); its operators are hidden friends, so doubles convert to it as they do to Dual.
template <int N>
struct Jet {
  double v = 0.0, d[N] = {};
  Jet() = default;
  Jet(double v_) : v(v_) {}
  static Jet seed(double v_, int i) {
    Jet a(v_);
    a.d[i] = 1.0;
    return a;
  }
  friend Jet operator+(const Jet& a, const Jet& b) {
    Jet r(a.v + b.v);
    for (int i = 0; i < N; ++i) r.d[i] = a.d[i] + b.d[i];
    return r;
  }
  friend Jet operator-(const Jet& a, const Jet& b) {
    Jet r(a.v - b.v);
    for (int i = 0; i < N; ++i) r.d[i] = a.d[i] - b.d[i];
    return r;
  }
  friend Jet operator-(const Jet& a) {
    Jet r(-a.v);
    for (int i = 0; i < N; ++i) r.d[i] = -a.d[i];
    return r;
  }
  friend Jet operator*(const Jet& a, const Jet& b) {
    Jet r(a.v * b.v);
    for (int i = 0; i < N; ++i) r.d[i] = a.d[i] * b.v + a.v * b.d[i];
    return r;
  }
  friend Jet operator/(const Jet& a, const Jet& b) {
    Jet r(a.v / b.v);
    for (int i = 0; i < N; ++i) r.d[i] = (a.d[i] - r.v * b.d[i]) / b.v;
    return r;
  }
  friend Jet sqrt(const Jet& a) {
    Jet r(std::sqrt(a.v));
    for (int i = 0; i < N; ++i) r.d[i] = a.d[i] / (2.0 * r.v);
    return r;
  }
  friend double value(const Jet& a) { return a.v; }
};

// Rest metric of one triangle: Gram matrix of the rest edges, its inverse and the rest area.
template <class T>
struct RestMetric {
  T G11, G12, G22, a11, a12, a22, A0;
};

// Vertex block B_ab = sum_im T_ia T_mb a^im of the regulariser E R (the rest-metric Laplacian of a
// triangle, per unit thickness and area; the same on each of the 3 coordinates): solver.cpp, patch.cpp.
inline void regulariser_block(const RestMetric<double>& m, double B[3][3]) {
  const double a[2][2] = {{m.a11, m.a12}, {m.a12, m.a22}};
  B[0][0] = a[0][0] + a[0][1] + a[1][0] + a[1][1];
  for (int i = 0; i < 2; ++i) {
    B[i + 1][0] = B[0][i + 1] = -(a[i][0] + a[i][1]);
    for (int j = 0; j < 2; ++j) B[i + 1][j + 1] = a[i][j];
  }
}

// Rest metric of the Gram matrix (G11, G12, G22) of the rest edges: the rest shape enters the
// element only through it (the rest-vertex pullback of pullback.cpp differentiates by G).
template <class T>
RestMetric<T> gram_metric(T G11, T G12, T G22) {
  using std::sqrt;
  RestMetric<T> m;
  m.G11 = G11;
  m.G12 = G12;
  m.G22 = G22;
  T det = m.G11 * m.G22 - m.G12 * m.G12;
  m.a11 = m.G22 / det;
  m.a22 = m.G11 / det;
  m.a12 = -m.G12 / det;
  m.A0 = sqrt(det) / 2.0;
  return m;
}

template <class T>
RestMetric<T> rest_metric(const T X[3][3]) {
  T E1[3], E2[3];
  for (int k = 0; k < 3; ++k) {
    E1[k] = X[1][k] - X[0][k];
    E2[k] = X[2][k] - X[0][k];
  }
  return gram_metric<T>(E1[0] * E1[0] + E1[1] * E1[1] + E1[2] * E1[2], E1[0] * E2[0] + E1[1] * E2[1] + E1[2] * E2[2],
                        E2[0] * E2[0] + E2[1] * E2[1] + E2[2] * E2[2]);
}

// Contravariant PK2 stress (S11, S12, S22) and energy density W of the SVK law.
// The current metric g may be double or T.
template <class T, class U>
void svk_stress(const RestMetric<T>& m, U g11, U g12, U g22, double c, double nu, T S[3], T& W) {
  T e11 = (g11 - m.G11) / 2.0, e12 = (g12 - m.G12) / 2.0, e22 = (g22 - m.G22) / 2.0;
  T tr = m.a11 * e11 + 2.0 * m.a12 * e12 + m.a22 * e22;
  T P11 = m.a11 * e11 + m.a12 * e12, P12 = m.a11 * e12 + m.a12 * e22;
  T P21 = m.a12 * e11 + m.a22 * e12, P22 = m.a12 * e12 + m.a22 * e22;
  T Q11 = P11 * m.a11 + P12 * m.a12, Q12 = P11 * m.a12 + P12 * m.a22, Q22 = P21 * m.a12 + P22 * m.a22;
  S[0] = c * (nu * tr * m.a11 + (1.0 - nu) * Q11);
  S[1] = c * (nu * tr * m.a12 + (1.0 - nu) * Q12);
  S[2] = c * (nu * tr * m.a22 + (1.0 - nu) * Q22);
  W = 0.5 * (S[0] * e11 + 2.0 * S[1] * e12 + S[2] * e22);
}

// Element energy t A0 W and internal nodal forces f (9, node-major) at current positions x for
// a stress law ``law(g11, g12, g22, S, W)`` of the current metric (contravariant PK2 S, energy
// density W): f1 = t A0 (S11 e1 + S12 e2), f2 = t A0 (S12 e1 + S22 e2), f0 = -(f1 + f2).
template <class T, class Law>
T membrane_force(const RestMetric<T>& m, const double x[3][3], double t, T f[9], Law&& law) {
  double e1[3], e2[3];
  for (int k = 0; k < 3; ++k) {
    e1[k] = x[1][k] - x[0][k];
    e2[k] = x[2][k] - x[0][k];
  }
  double g11 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2];
  double g12 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
  double g22 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
  T S[3], W;
  law(g11, g12, g22, S, W);
  T tA = t * m.A0;
  for (int k = 0; k < 3; ++k) {
    T f1 = tA * (S[0] * e1[k] + S[1] * e2[k]);
    T f2 = tA * (S[1] * e1[k] + S[2] * e2[k]);
    f[3 + k] = f1;
    f[6 + k] = f2;
    f[k] = -(f1 + f2);
  }
  return tA * W;
}

// Element energy and internal nodal forces f (9, node-major) of the SVK law at current positions x.
template <class T>
T svk_force(const RestMetric<T>& m, const double x[3][3], double t, double c, double nu, T f[9]) {
  return membrane_force(m, x, t, f, [&](double g11, double g12, double g22, T S[3], T& W) {
    svk_stress(m, g11, g12, g22, c, nu, S, W);
  });
}

// Exact element Hessian (9x9) of the SVK energy. `sreg` adds the geometric stiffness of an
// isotropic prestress sreg (Pa) -- used only as the solver's regularisation, not in the physics.
Mat9 svk_hessian(const RestMetric<double>& m, const double x[3][3], double t, double c, double nu, double sreg);

// Hessian blocks K[i][m] (3x3) with respect to the edge vectors e1, e2 -> node-major 9x9
// (e_i = x_i - x_0: H_ab = sum_im T_ia T_mb K_im with T_i0 = -1, T_ii = 1).
Mat9 edge_blocks_to_nodes(const Mat3 K[2][2]);

// Principal values of (1/J) F S F^T (Pa; membrane force per current length / rest thickness).
void svk_principal(const RestMetric<double>& m, const double x[3][3], double c, double nu, double out[2]);

}  // namespace pneuform
