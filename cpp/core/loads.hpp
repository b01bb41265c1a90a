// Loads on membrane triangles and their stiffness (exact derivatives). Plain Eigen. SI units.
//  * enclosed volume V = sum x0.(x1 x x2)/6 (pressure potential -p V; exact and symmetric when
//    every boundary vertex of the pressurised surface is fixed, or for a closed surface);
//  * per-face follower pressure: nodal force p m / 6 with m = (x1 - x0) x (x2 - x0), with its
//    non-symmetric stiffness (used when the rim is free);
//  * current-area load q (N/m^2 of current area, along -z): nodal force -q A(x)/3 e_z, with its
//    non-symmetric stiffness -q/3 e_z (dA/dx)^T.
#pragma once
#include <Eigen/Geometry>

#include "membrane.hpp"

namespace pneuform {

inline Mat3 skew(const Vec3& v) {
  Mat3 S;
  S << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return S;
}

// Signed volume of the cone (origin, triangle); gradient g (9) and Hessian H (9x9, symmetric).
double volume_terms(const double x[3][3], double g[9], Mat9* H);

// Follower pressure nodal forces per unit pressure f (9) and their derivative dfdx (9x9).
void follower_terms(const double x[3][3], double f[9], Mat9* dfdx);

// Current area A, its gradient dA (9).
double area_terms(const double x[3][3], double dA[9]);

}  // namespace pneuform
