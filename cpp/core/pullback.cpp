// Adjoint pullback: the products lam^T dR/dtheta of an adjoint vector lam (3n) with the residual
// sensitivities of sens_thickness, sens_rest, sens_pressure and sens_cable_* (model.cpp), without
// forming those matrices. The rest shape enters an element only through the Gram matrix G of its
// rest edges (membrane.hpp), so the rest-vertex part is forward-mode in the 3 entries of G (3 dual
// passes per element instead of the 9 of sens_rest) contracted with lam, then mapped to the rest
// vertices by dG/dX: G11 = E1.E1, G12 = E1.E2, G22 = E2.E2 with E1 = X1 - X0, E2 = X2 - X0.
#include "cable.hpp"
#include "loads.hpp"
#include "model.hpp"
#include "tension_field.hpp"

namespace pneuform {

Pullback Model::pullback(const Eigen::VectorXd& x, const Loads& L, const Eigen::VectorXd& lam) const {
  Pullback out;
  out.thickness = Eigen::VectorXd::Zero(nf_);
  out.rest = Eigen::VectorXd::Zero(3 * nv_);
  double xe[3][3], lm[3][3], f[9], g[9];
  const double* le = &lm[0][0];
  Dual fd[9];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    gather(e, lam.data(), lm);
    const RestMetric<double>& m = metric_[e];
    const double te = L.thickness[e], w = L.membrane_density * L.gravity * m.A0 / 3.0;
    // thickness: the element force per unit thickness (and the self-weight per unit thickness)
    if (wrinkling_)
      relaxed_force(m, xe, 1.0, c_, nu_, f);
    else
      svk_force(m, xe, 1.0, c_, nu_, f);
    double st = 0.0;
    for (int j = 0; j < 9; ++j) st += le[j] * (f[j] + (j % 3 == 2 ? w : 0.0));
    out.thickness[e] = st;
    // rest shape: d(lam_e . f_e) / dG by one dual pass per entry of G
    const double rho = L.membrane_density * L.gravity * te / 3.0;
    double sG[3];
    for (int k = 0; k < 3; ++k) {
      RestMetric<Dual> md = gram_metric<Dual>(Dual(m.G11, k == 0), Dual(m.G12, k == 1), Dual(m.G22, k == 2));
      if (wrinkling_)
        relaxed_force(md, xe, te, c_, nu_, fd);
      else
        svk_force(md, xe, te, c_, nu_, fd);
      double s = 0.0;
      for (int j = 0; j < 9; ++j) s += le[j] * (fd[j].d + (j % 3 == 2 ? rho * md.A0.d : 0.0));
      sG[k] = s;
    }
    double E1[3], E2[3];
    for (int k = 0; k < 3; ++k) {
      E1[k] = xrest_(tri_(e, 1), k) - xrest_(tri_(e, 0), k);
      E2[k] = xrest_(tri_(e, 2), k) - xrest_(tri_(e, 0), k);
    }
    for (int k = 0; k < 3; ++k) {
      const double g1 = 2.0 * sG[0] * E1[k] + sG[1] * E2[k], g2 = sG[1] * E1[k] + 2.0 * sG[2] * E2[k];
      out.rest[3 * tri_(e, 1) + k] += g1;
      out.rest[3 * tri_(e, 2) + k] += g2;
      out.rest[3 * tri_(e, 0) + k] -= g1 + g2;
    }
    // pressure: sens_pressure = -(load terms per unit pressure)
    if (L.follower)
      follower_terms(xe, g, nullptr);
    else
      volume_terms(xe, g, nullptr);
    for (int j = 0; j < 9; ++j) out.pressure -= le[j] * g[j];
  }
  out.cable_EA = Eigen::VectorXd::Zero(nc_);
  out.cable_rest_length = Eigen::VectorXd::Zero(nc_);
  double x0[3], x1[3], dEA[6], dl0[6], lc0[3], lc1[3];
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, x.data(), x0, x1);
    cable_ends(c, lam.data(), lc0, lc1);
    cable_sens(x0, x1, L.cable_EA[c], L.cable_rest_length[c], dEA, dl0);
    double a = 0.0, b = 0.0;
    for (int k = 0; k < 3; ++k) {
      a += lc0[k] * dEA[k] + lc1[k] * dEA[3 + k];
      b += lc0[k] * dl0[k] + lc1[k] * dl0[3 + k];
    }
    out.cable_EA[c] = a;
    out.cable_rest_length[c] = b;
  }
  return out;
}

}  // namespace pneuform
