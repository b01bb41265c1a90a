#include "model.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>

#include "loads.hpp"

namespace pneuform {

Model::Model(const RowMatX3d& rest, const RowMatX3i& triangles, const std::vector<char>& fixed_dof, double E,
             double nu, bool wrinkling, const Eigen::MatrixX2i& cables)
    : nv_(int(rest.rows())),
      nf_(int(triangles.rows())),
      E_(E),
      nu_(nu),
      c_(E / (1.0 - nu * nu)),
      wrinkling_(wrinkling),
      tri_(triangles) {
  if (int(fixed_dof.size()) != 3 * nv_) throw std::invalid_argument("fixed_dof must have 3 entries per vertex");
  init_cables(cables);
  fid_.assign(3 * nv_, -1);
  nfree_ = 0;
  for (int i = 0; i < 3 * nv_; ++i)
    if (!fixed_dof[i]) fid_[i] = nfree_++;
  set_rest(rest);
  // rim: vertices of edges used by one triangle only
  std::map<std::pair<int, int>, int> count;
  for (int e = 0; e < nf_; ++e)
    for (int a = 0; a < 3; ++a) {
      int i = tri_(e, a), j = tri_(e, (a + 1) % 3);
      ++count[{std::min(i, j), std::max(i, j)}];
    }
  rim_fixed_ = true;
  for (auto& kv : count)
    if (kv.second == 1)
      for (int v : {kv.first.first, kv.first.second})
        for (int k = 0; k < 3; ++k)
          if (fid_[3 * v + k] >= 0) rim_fixed_ = false;
  // free-dof sparsity pattern (full), positions of the element entries
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(size_t(nf_) * 81);
  for (int e = 0; e < nf_; ++e)
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < 9; ++c) {
        int i = fid_[3 * tri_(e, r / 3) + r % 3], j = fid_[3 * tri_(e, c / 3) + c % 3];
        if (i >= 0 && j >= 0) trip.emplace_back(i, j, 1.0);
      }
  cable_pattern(trip);
  K_.resize(nfree_, nfree_);
  K_.setFromTriplets(trip.begin(), trip.end());
  K_.makeCompressed();
  pos_.assign(size_t(nf_) * 81, -1);
  const int* outer = K_.outerIndexPtr();
  const int* inner = K_.innerIndexPtr();
  for (int e = 0; e < nf_; ++e)
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < 9; ++c) {
        int i = fid_[3 * tri_(e, r / 3) + r % 3], j = fid_[3 * tri_(e, c / 3) + c % 3];
        if (i < 0 || j < 0) continue;
        const int* p = std::lower_bound(inner + outer[j], inner + outer[j + 1], i);
        pos_[size_t(e) * 81 + r * 9 + c] = int(p - inner);
      }
  cable_positions();
  tpos_.resize(K_.nonZeros());
  for (int j = 0; j < nfree_; ++j)
    for (int q = outer[j]; q < outer[j + 1]; ++q) {
      const int i = inner[q];
      tpos_[q] = int(std::lower_bound(inner + outer[i], inner + outer[i + 1], j) - inner);
    }
  kvals_.assign(K_.nonZeros(), 0.0);
  rvals_.assign(K_.nonZeros(), 0.0);
}

void Model::set_rest(const RowMatX3d& rest) {
  if (rest.rows() != nv_) throw std::invalid_argument("rest vertices: wrong number of rows");
  xrest_ = rest;
  metric_.resize(nf_);
  for (int e = 0; e < nf_; ++e) {
    double X[3][3];
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < 3; ++k) X[a][k] = rest(tri_(e, a), k);
    metric_[e] = rest_metric<double>(X);
    if (!(metric_[e].A0 > 0.0) || !std::isfinite(metric_[e].a11))
      throw std::invalid_argument("rest triangle " + std::to_string(e) + " is degenerate (zero area)");
  }
  size_ = (rest.colwise().maxCoeff() - rest.colwise().minCoeff()).norm();
  have_state_ = state_factored_ = false;
}

void Model::gather(int e, const double* X, double x[3][3]) const {
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < 3; ++k) x[a][k] = X[3 * tri_(e, a) + k];
}

double Model::element(int e, const double* X, const Loads& L, double lam, double rint[9], double rext[9],
                      Mat9* H, int* state) const {
  double x[3][3];
  gather(e, X, x);
  const double t = L.thickness[e];
  double Pi;
  if (wrinkling_) {
    Pi = relaxed_force(metric_[e], x, t, c_, nu_, rint, state);
    if (H) *H = relaxed_hessian(metric_[e], x, t, c_, nu_, 0.0);
  } else {
    Pi = svk_force(metric_[e], x, t, c_, nu_, rint);
    if (H) *H = svk_hessian(metric_[e], x, t, c_, nu_, 0.0);
    if (state) *state = kTaut;
  }
  std::fill(rext, rext + 9, 0.0);
  const double p = lam * L.pressure;
  if (p != 0.0) {
    double g[9];
    Mat9 D;
    if (!L.follower) {
      Pi -= p * volume_terms(x, g, H ? &D : nullptr);
    } else {
      follower_terms(x, g, H ? &D : nullptr);
    }
    for (int k = 0; k < 9; ++k) rext[k] -= p * g[k];
    if (H) *H -= p * D;
  }
  const double q = lam * L.area_load;
  if (q != 0.0) {
    double dA[9];
    double A = area_terms(x, dA);
    for (int a = 0; a < 3; ++a) {
      rext[3 * a + 2] += q * A / 3.0;
      if (H)
        for (int j = 0; j < 9; ++j) (*H)(3 * a + 2, j) += q * dA[j] / 3.0;
    }
  }
  const double w = lam * L.membrane_density * L.gravity * t * metric_[e].A0 / 3.0;
  if (w != 0.0)
    for (int a = 0; a < 3; ++a) {
      rext[3 * a + 2] += w;
      Pi += w * x[a][2];
    }
  return Pi;
}

double Model::evaluate(const Eigen::VectorXd& x, const Loads& L, double lam, Eigen::VectorXd& r, double& scale,
                       double& eabs, bool matrix, int* nontaut, std::vector<signed char>* states,
                       Eigen::VectorXd* rint_out, Eigen::VectorXd* rext_out) {
  Eigen::VectorXd rint = Eigen::VectorXd::Zero(3 * nv_), rext = Eigen::VectorXd::Zero(3 * nv_);
  if (matrix) std::fill(kvals_.begin(), kvals_.end(), 0.0);
  double Pi = 0.0;
  eabs = 0.0;
  double fi[9], fe[9];
  Mat9 H;
  const double* X = x.data();
  if (nontaut) *nontaut = 0;
  if (states) states->resize(nf_);
  for (int e = 0; e < nf_; ++e) {
    int state = kTaut;
    double pe = element(e, X, L, lam, fi, fe, matrix ? &H : nullptr, &state);
    if (nontaut && state != kTaut) ++*nontaut;
    if (states) (*states)[e] = static_cast<signed char>(state);
    Pi += pe;
    eabs += std::abs(pe);
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < 3; ++k) {
        rint[3 * tri_(e, a) + k] += fi[3 * a + k];
        rext[3 * tri_(e, a) + k] += fe[3 * a + k];
      }
    if (matrix) {
      const int* p = &pos_[size_t(e) * 81];
      for (int c = 0; c < 9; ++c)
        for (int rr = 0; rr < 9; ++rr)
          if (p[rr * 9 + c] >= 0) kvals_[p[rr * 9 + c]] += H(rr, c);
    }
  }
  Pi += add_cables(X, L, rint, &eabs, matrix ? kvals_.data() : nullptr, nullptr);
  if (L.point_loads.size() == 3 * nv_) {
    rext -= lam * L.point_loads;
    double w = lam * L.point_loads.dot(x);
    Pi -= w;
    eabs += std::abs(w);
  }
  scale = std::max(rint.lpNorm<Eigen::Infinity>(), rext.lpNorm<Eigen::Infinity>());
  r = rint + rext;
  if (rint_out) rint_out->swap(rint);
  if (rext_out) rext_out->swap(rext);
  return Pi;
}

double Model::free_norm_inf(const Eigen::VectorXd& r) const {
  double m = 0.0;
  for (int i = 0; i < 3 * nv_; ++i)
    if (fid_[i] >= 0) m = std::max(m, std::abs(r[i]));
  return m;
}

double Model::energy(const Eigen::VectorXd& x, const Loads& L) const {
  double fi[9], fe[9], Pi = 0.0;
  for (int e = 0; e < nf_; ++e) Pi += element(e, x.data(), L, 1.0, fi, fe, nullptr);
  Eigen::VectorXd rc = Eigen::VectorXd::Zero(3 * nv_);
  Pi += add_cables(x.data(), L, rc, nullptr, nullptr, nullptr);
  if (L.point_loads.size() == 3 * nv_) Pi -= L.point_loads.dot(x);
  return Pi;
}

Eigen::VectorXd Model::residual(const Eigen::VectorXd& x, const Loads& L) const {
  Eigen::VectorXd r = Eigen::VectorXd::Zero(3 * nv_);
  double fi[9], fe[9];
  for (int e = 0; e < nf_; ++e) {
    element(e, x.data(), L, 1.0, fi, fe, nullptr);
    for (int j = 0; j < 9; ++j) r[3 * tri_(e, j / 3) + j % 3] += fi[j] + fe[j];
  }
  add_cables(x.data(), L, r, nullptr, nullptr, nullptr);
  if (L.point_loads.size() == 3 * nv_) r -= L.point_loads;
  return r;
}

Triplets Model::tangent(const Eigen::VectorXd& x, const Loads& L) const {
  Triplets t;
  t.reserve(size_t(nf_) * 81);
  double fi[9], fe[9];
  Mat9 H;
  for (int e = 0; e < nf_; ++e) {
    element(e, x.data(), L, 1.0, fi, fe, &H);
    for (int rr = 0; rr < 9; ++rr)
      for (int c = 0; c < 9; ++c)
        t.emplace_back(3 * tri_(e, rr / 3) + rr % 3, 3 * tri_(e, c / 3) + c % 3, H(rr, c));
  }
  Eigen::VectorXd rc = Eigen::VectorXd::Zero(3 * nv_);
  add_cables(x.data(), L, rc, nullptr, nullptr, &t);
  return t;
}

Triplets Model::sens_thickness(const Eigen::VectorXd& x, const Loads& L) const {
  Triplets t;
  t.reserve(size_t(nf_) * 9);
  double xe[3][3], f[9];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    if (wrinkling_)
      relaxed_force(metric_[e], xe, 1.0, c_, nu_, f);
    else
      svk_force(metric_[e], xe, 1.0, c_, nu_, f);
    const double w = L.membrane_density * L.gravity * metric_[e].A0 / 3.0;
    for (int j = 0; j < 9; ++j) t.emplace_back(3 * tri_(e, j / 3) + j % 3, e, f[j] + (j % 3 == 2 ? w : 0.0));
  }
  return t;
}

Triplets Model::sens_rest(const Eigen::VectorXd& x, const Loads& L) const {
  Triplets t;
  t.reserve(size_t(nf_) * 81);
  double xe[3][3];
  Dual X[3][3], f[9];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    const double te = L.thickness[e], rho = L.membrane_density * L.gravity * te / 3.0;
    for (int c = 0; c < 9; ++c) {
      for (int a = 0; a < 3; ++a)
        for (int k = 0; k < 3; ++k) X[a][k] = Dual(xrest_(tri_(e, a), k), (3 * a + k == c) ? 1.0 : 0.0);
      RestMetric<Dual> m = rest_metric<Dual>(X);
      if (wrinkling_)
        relaxed_force(m, xe, te, c_, nu_, f);
      else
        svk_force(m, xe, te, c_, nu_, f);
      const int col = 3 * tri_(e, c / 3) + c % 3;
      for (int j = 0; j < 9; ++j) {
        double v = f[j].d + (j % 3 == 2 ? rho * m.A0.d : 0.0);
        if (v != 0.0) t.emplace_back(3 * tri_(e, j / 3) + j % 3, col, v);
      }
    }
  }
  return t;
}

Eigen::VectorXd Model::sens_pressure(const Eigen::VectorXd& x, const Loads& L) const {
  Eigen::VectorXd r = Eigen::VectorXd::Zero(3 * nv_);
  double xe[3][3], g[9];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    if (L.follower)
      follower_terms(xe, g, nullptr);
    else
      volume_terms(xe, g, nullptr);
    for (int j = 0; j < 9; ++j) r[3 * tri_(e, j / 3) + j % 3] -= g[j];
  }
  return r;
}

Eigen::VectorXd Model::sens_area_load(const Eigen::VectorXd& x) const {
  Eigen::VectorXd r = Eigen::VectorXd::Zero(3 * nv_);
  double xe[3][3], dA[9];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    double A = area_terms(xe, dA);
    for (int a = 0; a < 3; ++a) r[3 * tri_(e, a) + 2] += A / 3.0;
  }
  return r;
}

Eigen::MatrixXd Model::principal_stress(const Eigen::VectorXd& x) const {
  Eigen::MatrixXd s(nf_, 2);
  double xe[3][3], out[2];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    if (wrinkling_)
      relaxed_principal(metric_[e], xe, c_, nu_, out, nullptr, nullptr);
    else
      svk_principal(metric_[e], xe, c_, nu_, out);
    s(e, 0) = out[0];
    s(e, 1) = out[1];
  }
  return s;
}

void Model::tension_state(const Eigen::VectorXd& x, Eigen::VectorXi& state, RowMatX3d& dir) const {
  state.resize(nf_);
  dir.setZero(nf_, 3);
  double xe[3][3], out[2], d[3];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    int s = kTaut;
    relaxed_principal(metric_[e], xe, c_, nu_, out, &s, d);
    state[e] = s;
    for (int k = 0; k < 3; ++k) dir(e, k) = d[k];
  }
}

}  // namespace pneuform

namespace pneuform {

Eigen::VectorXd Model::residual_floor(const Eigen::VectorXd& x, const Loads& L, double lam) const {
  const double eps = std::numeric_limits<double>::epsilon();
  Eigen::VectorXd fl = Eigen::VectorXd::Zero(3 * nv_);
  const double* X = x.data();
  double fi[9], fe[9], xe[3][3];
  Mat9 H;
  for (int e = 0; e < nf_; ++e) {
    element(e, X, L, lam, fi, fe, &H);
    gather(e, X, xe);
    const RestMetric<double>& m = metric_[e];
    const double tA = L.thickness[e] * m.A0;
    Vec3 e1, e2;
    for (int k = 0; k < 3; ++k) {
      e1[k] = xe[1][k] - xe[0][k];
      e2[k] = xe[2][k] - xe[0][k];
    }
    const double n1 = e1.norm(), n2 = e2.norm();
    double fl9[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    // (1) rounding of g_ij (edge differences and dot products: a few eps |e_i||e_j|), through the
    // linear map g -> S -> f; each of the three components separately, absolute values summed.
    const double dg[3] = {4.0 * eps * n1 * n1, 4.0 * eps * n1 * n2, 4.0 * eps * n2 * n2};
    // (the relaxed law is nonlinear in g: its derivative at the current g, by forward mode)
    const RestMetric<Dual> md{m.G11, m.G12, m.G22, m.a11, m.a12, m.a22, m.A0};
    for (int c = 0; c < 3; ++c) {
      double S[3], W;
      if (wrinkling_) {
        Dual Sd[3], Wd;
        relaxed_stress(md, Dual(n1 * n1, c == 0 ? 1.0 : 0.0), Dual(e1.dot(e2), c == 1 ? 1.0 : 0.0),
                       Dual(n2 * n2, c == 2 ? 1.0 : 0.0), c_, nu_, Sd, Wd);
        for (int k = 0; k < 3; ++k) S[k] = Sd[k].d;
      } else {
        svk_stress(m, m.G11 + (c == 0 ? 1.0 : 0.0), m.G12 + (c == 1 ? 1.0 : 0.0), m.G22 + (c == 2 ? 1.0 : 0.0), c_,
                   nu_, S, W);
      }
      for (int k = 0; k < 3; ++k) {
        const double f1 = tA * (S[0] * e1[k] + S[1] * e2[k]), f2 = tA * (S[1] * e1[k] + S[2] * e2[k]);
        fl9[3 + k] += dg[c] * std::abs(f1);
        fl9[6 + k] += dg[c] * std::abs(f2);
        fl9[k] += dg[c] * std::abs(f1 + f2);
      }
    }
    // (2) eps x the terms summed into the nodal forces
    {
      double S[3], W;
      if (wrinkling_)
        relaxed_stress(m, n1 * n1, e1.dot(e2), n2 * n2, c_, nu_, S, W);
      else
        svk_stress(m, n1 * n1, e1.dot(e2), n2 * n2, c_, nu_, S, W);
      for (int k = 0; k < 3; ++k) {
        const double a1 = tA * (std::abs(S[0] * e1[k]) + std::abs(S[1] * e2[k]));
        const double a2 = tA * (std::abs(S[1] * e1[k]) + std::abs(S[2] * e2[k]));
        fl9[3 + k] += 4.0 * eps * a1;
        fl9[6 + k] += 4.0 * eps * a2;
        fl9[k] += 4.0 * eps * (a1 + a2);
      }
    }
    // (3) loads: volume gradient x_b x x_c / 6 (cancels between elements far from the origin),
    // follower / area terms (|e1||e2|), self-weight and assembly of the element forces
    const double p = std::abs(lam * L.pressure), q = std::abs(lam * L.area_load);
    for (int a = 0; a < 3; ++a) {
      double pv;
      if (L.follower) {
        pv = p * n1 * n2 / 6.0;
      } else {
        const int b = (a + 1) % 3, cc = (a + 2) % 3;
        pv = p * Vec3(xe[b][0], xe[b][1], xe[b][2]).norm() * Vec3(xe[cc][0], xe[cc][1], xe[cc][2]).norm() / 6.0;
      }
      for (int k = 0; k < 3; ++k) fl9[3 * a + k] += 4.0 * eps * (pv + std::abs(fi[3 * a + k]) + std::abs(fe[3 * a + k]));
      fl9[3 * a + 2] += 4.0 * eps * q * n1 * n2 / 6.0;
    }
    // (4) stiffness x spacing of representable positions
    for (int r = 0; r < 9; ++r) {
      double s = 0.0;
      for (int c = 0; c < 9; ++c) s += std::abs(H(r, c)) * std::abs(xe[c / 3][c % 3]);
      fl9[r] += eps * s;
    }
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < 3; ++k) fl[3 * tri_(e, a) + k] += fl9[3 * a + k];
  }
  cable_floor(X, L, fl);
  if (L.point_loads.size() == 3 * nv_) fl += 4.0 * eps * std::abs(lam) * L.point_loads.cwiseAbs();
  return fl;
}

}  // namespace pneuform

// ---------------------------------------------------------------------------------------------
// Cables (cable.hpp): tension-only two-node elements in the same pattern as the triangles.
// ---------------------------------------------------------------------------------------------
namespace pneuform {

void Model::init_cables(const Eigen::MatrixX2i& cables) {
  nc_ = int(cables.rows());
  cab_ = cables;
  for (int c = 0; c < nc_; ++c) {
    for (int a = 0; a < 2; ++a)
      if (cab_(c, a) < 0 || cab_(c, a) >= nv_)
        throw std::invalid_argument("cable " + std::to_string(c) + ": vertex " + std::to_string(cab_(c, a)) +
                                    " is out of range 0.." + std::to_string(nv_ - 1));
    if (cab_(c, 0) == cab_(c, 1))
      throw std::invalid_argument("cable " + std::to_string(c) + " joins vertex " + std::to_string(cab_(c, 0)) +
                                  " to itself");
  }
}

void Model::cable_pattern(std::vector<Eigen::Triplet<double>>& trip) const {
  for (int c = 0; c < nc_; ++c)
    for (int r = 0; r < 6; ++r)
      for (int q = 0; q < 6; ++q) {
        int i = fid_[3 * cab_(c, r / 3) + r % 3], j = fid_[3 * cab_(c, q / 3) + q % 3];
        if (i >= 0 && j >= 0) trip.emplace_back(i, j, 1.0);
      }
}

void Model::cable_positions() {
  cpos_.assign(size_t(nc_) * 36, -1);
  const int* outer = K_.outerIndexPtr();
  const int* inner = K_.innerIndexPtr();
  for (int c = 0; c < nc_; ++c)
    for (int r = 0; r < 6; ++r)
      for (int q = 0; q < 6; ++q) {
        int i = fid_[3 * cab_(c, r / 3) + r % 3], j = fid_[3 * cab_(c, q / 3) + q % 3];
        if (i < 0 || j < 0) continue;
        const int* p = std::lower_bound(inner + outer[j], inner + outer[j + 1], i);
        cpos_[size_t(c) * 36 + r * 6 + q] = int(p - inner);
      }
}

void Model::cable_ends(int c, const double* X, double x0[3], double x1[3]) const {
  for (int k = 0; k < 3; ++k) {
    x0[k] = X[3 * cab_(c, 0) + k];
    x1[k] = X[3 * cab_(c, 1) + k];
  }
}

double Model::add_cables(const double* X, const Loads& L, Eigen::VectorXd& r, double* eabs, double* kv,
                         Triplets* t) const {
  double Pi = 0.0, x0[3], x1[3], f[6];
  Mat6 H;
  const bool matrix = kv || t;
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, X, x0, x1);
    const double w = cable_element(x0, x1, L.cable_EA[c], L.cable_rest_length[c], f, matrix ? &H : nullptr);
    Pi += w;
    if (eabs) *eabs += std::abs(w);
    for (int j = 0; j < 6; ++j) r[3 * cab_(c, j / 3) + j % 3] += f[j];
    if (kv) {
      const int* p = &cpos_[size_t(c) * 36];
      for (int rr = 0; rr < 6; ++rr)
        for (int q = 0; q < 6; ++q)
          if (p[rr * 6 + q] >= 0) kv[p[rr * 6 + q]] += H(rr, q);
    }
    if (t)
      for (int rr = 0; rr < 6; ++rr)
        for (int q = 0; q < 6; ++q)
          t->emplace_back(3 * cab_(c, rr / 3) + rr % 3, 3 * cab_(c, q / 3) + q % 3, H(rr, q));
  }
  return Pi;
}

Triplets Model::sens_cable(const Eigen::VectorXd& x, const Loads& L, bool rest_length) const {
  Triplets t;
  t.reserve(size_t(nc_) * 6);
  double x0[3], x1[3], dEA[6], dl0[6];
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, x.data(), x0, x1);
    cable_sens(x0, x1, L.cable_EA[c], L.cable_rest_length[c], dEA, dl0);
    const double* d = rest_length ? dl0 : dEA;
    for (int j = 0; j < 6; ++j) t.emplace_back(3 * cab_(c, j / 3) + j % 3, c, d[j]);
  }
  return t;
}

Triplets Model::sens_cable_EA(const Eigen::VectorXd& x, const Loads& L) const { return sens_cable(x, L, false); }

Triplets Model::sens_cable_rest_length(const Eigen::VectorXd& x, const Loads& L) const {
  return sens_cable(x, L, true);
}

Eigen::VectorXd Model::cable_forces(const Eigen::VectorXd& x, const Loads& L) const {
  Eigen::VectorXd N(nc_);
  double x0[3], x1[3];
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, x.data(), x0, x1);
    N[c] = cable_force(x0, x1, L.cable_EA[c], L.cable_rest_length[c], nullptr);
  }
  return N;
}

Eigen::VectorXi Model::cable_state(const Eigen::VectorXd& x, const Loads& L) const {
  Eigen::VectorXi s(nc_);
  double x0[3], x1[3];
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, x.data(), x0, x1);
    cable_force(x0, x1, L.cable_EA[c], L.cable_rest_length[c], &s[c]);
  }
  return s;
}

// Regulariser of the solver (solver.cpp): the geometric stiffness of a tension mu EA in every cable
// (mu the regularisation strain, the same as the triangles' prestress mu E), scaled by 1/E as
// rvals_ is: EA / (E l0) [I -I; -I I]. It makes slack cables and the vertices they hold solvable.
void Model::cable_regulariser(const Loads& L) {
  for (int c = 0; c < nc_; ++c) {
    const double w = L.cable_EA[c] / (E_ * L.cable_rest_length[c]);
    const int* p = &cpos_[size_t(c) * 36];
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b)
        for (int k = 0; k < 3; ++k) {
          const int q = p[(3 * a + k) * 6 + 3 * b + k];
          if (q >= 0) rvals_[q] += (a == b ? w : -w);
        }
  }
}

// Round-off bound of the cable forces (added to residual_floor): eps x the summed terms and the
// stiffness times the spacing of representable positions, as for the triangles.
void Model::cable_floor(const double* X, const Loads& L, Eigen::VectorXd& fl) const {
  const double eps = std::numeric_limits<double>::epsilon();
  double x0[3], x1[3], f[6];
  Mat6 H;
  for (int c = 0; c < nc_; ++c) {
    cable_ends(c, X, x0, x1);
    cable_element(x0, x1, L.cable_EA[c], L.cable_rest_length[c], f, &H);
    for (int r = 0; r < 6; ++r) {
      double s = 0.0;
      for (int q = 0; q < 6; ++q) s += std::abs(H(r, q)) * std::abs(q < 3 ? x0[q] : x1[q - 3]);
      fl[3 * cab_(c, r / 3) + r % 3] += 4.0 * eps * std::abs(f[r]) + eps * s;
    }
  }
}

}  // namespace pneuform

namespace pneuform {

double Model::taut_penalty(const Eigen::VectorXd& x, double s0, double delta, Eigen::VectorXd& gx,
                           Eigen::VectorXd& grest) const {
  if (x.size() != 3 * nv_) throw std::invalid_argument("taut_penalty: x must have 3n entries");
  gx = Eigen::VectorXd::Zero(3 * nv_);
  Eigen::VectorXd dN = Eigen::VectorXd::Zero(3 * nv_), dD = Eigen::VectorXd::Zero(3 * nv_);
  const double inv_e2 = 1.0 / (E_ * E_);
  double N = 0.0, D = 0.0;
  // a face enters only through its rest and current metrics (G11, G12, G22; g11, g12, g22): one
  // pass of a 6-seed dual gives A_e and S2_e with their derivatives by those six, chained to the
  // vertices by dG11/dE1 = 2 E1, dG12/dE1 = E2, dG12/dE2 = E1, dG22/dE2 = 2 E2 (E = rest edges;
  // the same for g and the current edges)
  using J6 = Jet<6>;
  // adds a . d(G11, G12, G22)/d(vertices) of face e with edges e1, e2 to out
  auto chain = [&](int e, const double a[3], const double e1[3], const double e2[3], Eigen::VectorXd& out) {
    for (int k = 0; k < 3; ++k) {
      const double g1 = 2.0 * a[0] * e1[k] + a[1] * e2[k], g2 = a[1] * e1[k] + 2.0 * a[2] * e2[k];
      out[3 * tri_(e, 1) + k] += g1;
      out[3 * tri_(e, 2) + k] += g2;
      out[3 * tri_(e, 0) + k] -= g1 + g2;
    }
  };
  double xe[3][3], E1[3], E2[3], e1[3], e2[3];
  for (int e = 0; e < nf_; ++e) {
    gather(e, x.data(), xe);
    for (int k = 0; k < 3; ++k) {
      e1[k] = xe[1][k] - xe[0][k];
      e2[k] = xe[2][k] - xe[0][k];
      E1[k] = xrest_(tri_(e, 1), k) - xrest_(tri_(e, 0), k);
      E2[k] = xrest_(tri_(e, 2), k) - xrest_(tri_(e, 0), k);
    }
    const RestMetric<double>& m0 = metric_[e];
    const RestMetric<J6> m = gram_metric<J6>(J6::seed(m0.G11, 0), J6::seed(m0.G12, 1), J6::seed(m0.G22, 2));
    const J6 g11 = J6::seed(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2], 3);
    const J6 g12 = J6::seed(e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2], 4);
    const J6 g22 = J6::seed(e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2], 5);
    const J6 S2 = svk_minor_stress(m, g11, g12, g22, c_, nu_, delta);
    const double short_ = s0 - S2.v;  // shortfall of the minor stress below the pretension (Pa)
    const bool active = short_ > 0.0;
    const double phi = active ? short_ * short_ * inv_e2 : 0.0;
    N += m0.A0 * phi;
    D += m0.A0;
    chain(e, m.A0.d, E1, E2, dD);
    if (!active) continue;
    const double w = m0.A0 * (-2.0 * short_ * inv_e2);  // d(A_e phi_e) / dS2 at fixed A_e
    const double aN[3] = {m.A0.d[0] * phi + w * S2.d[0], m.A0.d[1] * phi + w * S2.d[1], m.A0.d[2] * phi + w * S2.d[2]};
    chain(e, aN, E1, E2, dN);
    const double ax[3] = {w * S2.d[3], w * S2.d[4], w * S2.d[5]};
    chain(e, ax, e1, e2, gx);
  }
  if (!(D > 0.0)) {
    grest = Eigen::VectorXd::Zero(3 * nv_);
    return 0.0;
  }
  const double Phi = N / D;
  gx /= D;
  grest = (dN - Phi * dD) / D;
  return Phi;
}

}  // namespace pneuform
