// Tension-field (relaxed) St. Venant-Kirchhoff membrane: a membrane that carries no compression.
// Plain Eigen, no Python. SI units.
//
// Frame-free like the plain element (membrane.hpp): rest Gram matrix G (inverse a), covariant
// Green strain eps = (g - G)/2. The principal strains E1 >= E2 are the eigenvalues of the mixed
// tensor A = a eps, i.e. of the generalised problem eps v = E G v; v, w are the eigenvectors
// normalised in the rest metric (v^T G v = w^T G w = 1, v^T G w = 0), with contravariant edge
// components. With Y = E (Young's modulus) and c = Y / (1 - nu^2), the relaxed energy per rest
// area (Pipkin 1986, Steigmann 1990) is, by the mixed criterion on the principal PK2 stresses
// S1 = c (E1 + nu E2) >= S2 = c (E2 + nu E1) (same signs as the Cauchy principal stresses):
//   taut      (S2 > 0, i.e. E2 > -nu E1):        W = SVK = c/2 (E1^2 + 2 nu E1 E2 + E2^2)
//   wrinkled  (E2 <= -nu E1 and E1 > 0):         W = Y E1^2 / 2
//   slack     (E1 <= 0):                         W = 0.
// W is C1 across the state boundaries (the wrinkled energy is the SVK energy at the lateral
// strain E2 = -nu E1 that makes S2 = 0), not C2.
//
// Wrinkled stress and exact tangent. dE1 = v^T deps v, so S^ij = dW/deps_ij = Y E1 v^i v^j
// (uniaxial along the current direction p = v^1 e1 + v^2 e2). The second derivative of the
// eigenvalue, d2E1 = 2 (v^T deps w)^2 / (E1 - E2) -- the implicit derivative of the wrinkle
// (lateral) strain E2 being free -- gives the material tangent
//   C = Y (v v)(v v) + beta M M,   M = (v w + w v)/2,   beta = 2 Y E1 / (E1 - E2) = Y E1 / disc,
// positive semi-definite (E1 > 0, E1 - E2 >= (1 + nu) E1 > 0 in the wrinkled state, so beta is
// bounded by 2Y/(1 + nu) even as E1 -> 0). With f_i = tA S^il e_l the Hessian blocks are
//   K_im = tA [Y E1 v^i v^m I + Y v^i v^m p p^T + beta/4 (v^i q + w^i p)(v^m q + w^m p)^T],
// q = w^1 e1 + w^2 e2. It has no stiffness against the lateral strain w w (the wrinkles), and a
// slack face none at all: the Newton solver keeps a regularisation of 1e-8 E (a prestress of the
// geometric stiffness R, solver.cpp) while any face is wrinkled or slack.
// At exactly zero strain (the usual start) the energy is 0 in every branch; the tangent there is
// taken from the taut side (the SVK tangent, the limit of the taut Hessians), so a Newton start
// at the rest shape sees the in-plane stiffness as the plain SVK solve does.
//
// Every function is templated on the rest-metric scalar T (double, or Dual for exact rest-vertex
// sensitivities); the current metric g may be double or T. Branches are decided on values.
#pragma once
#include "membrane.hpp"

namespace pneuform {

enum TensionState : int { kTaut = 0, kWrinkled = 1, kSlack = 2 };

// Principal strains and state of one face; v, w (contravariant, G-normalised) only in the
// wrinkled state (and when `vectors` is true).
template <class T>
struct TensionInfo {
  int state = kSlack;
  T E1, E2, disc;  // E1 - E2 = 2 disc
  T v[2], w[2];
};

template <class T, class U>
int tension_info(const RestMetric<T>& m, U g11, U g12, U g22, double nu, TensionInfo<T>& I, bool vectors = true) {
  using std::sqrt;
  T e11 = (g11 - m.G11) / 2.0, e12 = (g12 - m.G12) / 2.0, e22 = (g22 - m.G22) / 2.0;
  // mixed strain A = a eps
  T A11 = m.a11 * e11 + m.a12 * e12, A12 = m.a11 * e12 + m.a12 * e22;
  T A21 = m.a12 * e11 + m.a22 * e12, A22 = m.a12 * e12 + m.a22 * e22;
  T tr = A11 + A22, h = (A11 - A22) / 2.0;
  T d2 = h * h + A12 * A21;  // ((E1 - E2)/2)^2 >= 0 (A is self-adjoint in the metric G)
  const double d2v = value(d2) > 0.0 ? value(d2) : 0.0;
  const double E1v = value(tr) / 2.0 + std::sqrt(d2v), E2v = value(tr) / 2.0 - std::sqrt(d2v);
  if (E1v <= 0.0)
    I.state = kSlack;
  else if (E2v > -nu * E1v)
    I.state = kTaut;
  else
    I.state = kWrinkled;
  if (I.state != kWrinkled || !vectors) {
    I.disc = T(std::sqrt(d2v));
    I.E1 = T(E1v);
    I.E2 = T(E2v);
    return I.state;
  }
  // wrinkled: d2 >= ((1 + nu) E1 / 2)^2 > 0, sqrt is smooth
  I.disc = sqrt(d2);
  I.E1 = tr / 2.0 + I.disc;
  I.E2 = tr / 2.0 - I.disc;
  // eigenvectors from the row of (A - E I) without cancellation: E1 - A22 = disc + h, E1 - A11 = disc - h
  T v1, v2, w1, w2;
  if (value(h) >= 0.0) {
    v1 = I.disc + h;
    v2 = A21;
    w1 = A12;
    w2 = -(I.disc + h);
  } else {
    v1 = A12;
    v2 = I.disc - h;
    w1 = I.disc - h;
    w2 = -A21;
  }
  T nv = sqrt(m.G11 * v1 * v1 + 2.0 * m.G12 * v1 * v2 + m.G22 * v2 * v2);
  T nw = sqrt(m.G11 * w1 * w1 + 2.0 * m.G12 * w1 * w2 + m.G22 * w2 * w2);
  I.v[0] = v1 / nv;
  I.v[1] = v2 / nv;
  I.w[0] = w1 / nw;
  I.w[1] = w2 / nw;
  return I.state;
}

// Contravariant PK2 stress (S11, S12, S22) and energy density W of the relaxed law; returns the state.
template <class T, class U>
int relaxed_stress(const RestMetric<T>& m, U g11, U g12, U g22, double c, double nu, T S[3], T& W,
                   TensionInfo<T>* info = nullptr) {
  TensionInfo<T> local;
  TensionInfo<T>& I = info ? *info : local;
  tension_info(m, g11, g12, g22, nu, I);
  if (I.state == kTaut) {
    svk_stress(m, g11, g12, g22, c, nu, S, W);
  } else if (I.state == kWrinkled) {
    const double Y = c * (1.0 - nu * nu);
    T s = Y * I.E1;
    S[0] = s * I.v[0] * I.v[0];
    S[1] = s * I.v[0] * I.v[1];
    S[2] = s * I.v[1] * I.v[1];
    W = 0.5 * Y * I.E1 * I.E1;
  } else {
    S[0] = S[1] = S[2] = W = T(0.0);
  }
  return I.state;
}

// Element energy and internal nodal forces f (9, node-major) of the relaxed law; state out.
template <class T>
T relaxed_force(const RestMetric<T>& m, const double x[3][3], double t, double c, double nu, T f[9],
                int* state = nullptr) {
  return membrane_force(m, x, t, f, [&](double g11, double g12, double g22, T S[3], T& W) {
    int s = relaxed_stress(m, g11, g12, g22, c, nu, S, W);
    if (state) *state = s;
  });
}

// Exact element Hessian (9x9) of the relaxed energy (see the header comment; taut: svk_hessian,
// slack: zero). `sreg` as in svk_hessian.
Mat9 relaxed_hessian(const RestMetric<double>& m, const double x[3][3], double t, double c, double nu, double sreg);

// Principal values of (1/J) F S F^T with the relaxed S (Pa); state and the unit current tension
// direction (wrinkled faces; zero otherwise) out.
void relaxed_principal(const RestMetric<double>& m, const double x[3][3], double c, double nu, double out[2],
                       int* state, double dir[3]);

}  // namespace pneuform

namespace pneuform {

// Minor principal 2nd Piola-Kirchhoff stress of the plain SVK law, S2 = c (E2 + nu E1) (Pa), from
// the principal strains of the mixed strain a eps with the discriminant smoothed,
// E1,2 = tr/2 +- sqrt(((E1 - E2)/2)^2 + delta^2), so that S2 is smooth also at equal principal
// strains (an error of at most c delta). It is the stress a taut membrane would carry: negative
// where the tension field wrinkles (its size measures the wrinkle strain), so a penalty on it is
// not flat inside wrinkled regions. Templated on T (double or Dual) for rest and current metric.
template <class T>
T svk_minor_stress(const RestMetric<T>& m, const T& g11, const T& g12, const T& g22, double c, double nu,
                   double delta) {
  T e11 = (g11 - m.G11) / 2.0, e12 = (g12 - m.G12) / 2.0, e22 = (g22 - m.G22) / 2.0;
  T A11 = m.a11 * e11 + m.a12 * e12, A12 = m.a11 * e12 + m.a12 * e22;
  T A21 = m.a12 * e11 + m.a22 * e12, A22 = m.a12 * e12 + m.a22 * e22;
  T tr = A11 + A22, h = (A11 - A22) / 2.0;
  T d2 = h * h + A12 * A21 + T(delta * delta);
  if (value(d2) <= 0.0) d2 = T(delta * delta);  // round-off guard (d2 >= delta^2 in exact arithmetic)
  using std::sqrt;
  T disc = sqrt(d2);
  return c * (tr / 2.0 - disc + nu * (tr / 2.0 + disc));
}

}  // namespace pneuform
