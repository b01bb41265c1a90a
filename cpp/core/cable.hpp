// Tension-only cable element: two nodes, axial stiffness EA (N), rest length l0 (m). Plain Eigen. SI units.
//
// Law: one-dimensional St. Venant-Kirchhoff (the membrane triangles' law on a line). With d = x1 - x0,
// l = |d| and the Green-Lagrange strain e = (l^2 - l0^2) / (2 l0^2), the stored energy of a taut cable
// is W = EA l0 e^2 / 2 and the axial force N = EA e l / l0 (= EA (l - l0) / l0 to first order in the
// strain; at 1 % strain N is 1.5 % above the engineering-strain law). This is the law of Kratos'
// CableElement3D2N / TrussConstitutiveLaw, the peer of benchmarks/bench_cables.py.
//
// Tension only, regularised: e is replaced by s(e) in the force, W = EA l0 phi(e) with phi' = s:
//   s(e) = 0                      e <= 0          (slack: no force, no stiffness)
//   s(e) = delta S(e / delta)     0 < e < delta   (S(t) = 6 t^3 - 8 t^4 + 3 t^5)
//   s(e) = e                      e >= delta      (the exact law above)
// S' = t^2 (18 - 32 t + 15 t^2) >= 0 (max 1.512 at t = 0.6) with S(0) = S'(0) = S''(0) = 0,
// S(1) = S'(1) = 1, S''(1) = 0, so s is C2 and the tangent C1: Newton stays quadratic through the
// kink, the force is exactly zero for a cable no longer than l0 and exactly the law above from a
// strain delta = kCableBand (1e-5) on. phi(e) = delta^2 (1.5 t^4 - 1.6 t^5 + 0.5 t^6) in the band,
// e^2 / 2 - 0.1 delta^2 beyond.
#pragma once
#include <Eigen/Core>

namespace pneuform {

constexpr double kCableBand = 1e-5;  // Green-Lagrange strain width of the smoothed slack/taut transition

using Mat6 = Eigen::Matrix<double, 6, 6>;

// s(e), s'(e) and phi(e) of the regularised law (see above).
void cable_law(double e, double& s, double& ds, double& phi);

// Energy of one cable; nodal forces f (6: node 0 then node 1, = dW/dx); tangent H (6x6) if given.
double cable_element(const double x0[3], const double x1[3], double EA, double l0, double f[6], Mat6* H);

// d f / d EA and d f / d l0 (6 each).
void cable_sens(const double x0[3], const double x1[3], double EA, double l0, double dEA[6], double dl0[6]);

// Axial force N = EA s(e) l / l0 (N, >= 0) and state: 0 taut (e >= delta), 1 transition
// (0 < e < delta), 2 slack (e <= 0).
double cable_force(const double x0[3], const double x1[3], double EA, double l0, int* state);

}  // namespace pneuform
