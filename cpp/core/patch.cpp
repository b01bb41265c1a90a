// Local correction of the tension-field front (solver.cpp calls it after a full Newton step that
// changed the state of some faces).
//
// Where faces switch between taut and wrinkled, a Newton step of the whole membrane linearises
// each face on the branch of the relaxed law it is on: a face about to wrinkle is modelled stiff
// against its lateral strain, one about to become taut as free. The step then gets the front
// only about one row of faces further per iteration, while the rest of the membrane is already
// converging quadratically (the 10k-triangle wrinkling square of bench_membrane.py: 7 Newton
// iterations whose only work is the front). The correction solves the same equilibrium on a
// small patch instead: the faces that changed state grown by kPatchRings rings, its vertices
// free where every face around them is in the patch, all other vertices held. One Newton step
// with an Armijo line search on the patch's potential (the faces of the patch, the point loads
// of its vertices: with the other vertices held that is the total potential up to a constant),
// factorised by a simplicial LDL^T of the patch tangent (+ mu E R, mu of the global iteration,
// at least 1e-8). It changes only where the global iteration goes (the converged state and its
// test are those of the global Newton iteration), not the law, the tangent or the residual.
// Only for conservative loads without cables (a cable's force is not in the face loop) and only
// while the patch is small (at most a quarter of the faces); skipped when the patch tangent is
// not positive definite or the line search fails.
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>

#include "model.hpp"

namespace pneuform {

namespace {
constexpr int kPatchRings = 2;  // rings of faces around those that changed state
}  // namespace

bool Model::local_correction(Eigen::VectorXd& x, const Loads& L, double lam, double mu,
                             const std::vector<signed char>& before, std::vector<signed char>& after,
                             Eigen::VectorXd& rint, Eigen::VectorXd& rext, double& Pi, double& eabs, int& nontaut) {
  if (nc_ > 0 || !L.conservative() || before.size() != size_t(nf_) || after.size() != size_t(nf_)) return false;
  if (vface_start_.empty()) {  // vertex -> faces (CSR), once per model
    vface_start_.assign(nv_ + 1, 0);
    for (int e = 0; e < nf_; ++e)
      for (int a = 0; a < 3; ++a) ++vface_start_[tri_(e, a) + 1];
    for (int v = 0; v < nv_; ++v) vface_start_[v + 1] += vface_start_[v];
    vface_.resize(vface_start_[nv_]);
    std::vector<int> fill(vface_start_.begin(), vface_start_.end() - 1);
    for (int e = 0; e < nf_; ++e)
      for (int a = 0; a < 3; ++a) vface_[fill[tri_(e, a)]++] = e;
  }
  std::vector<char> in(nf_, 0);
  std::vector<int> faces;
  for (int e = 0; e < nf_; ++e)
    if (before[e] != after[e]) {
      in[e] = 1;
      faces.push_back(e);
    }
  if (faces.empty()) return false;
  for (int ring = 0; ring < kPatchRings; ++ring) {
    const size_t n = faces.size();
    for (size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a) {
        const int v = tri_(faces[i], a);
        for (int q = vface_start_[v]; q < vface_start_[v + 1]; ++q)
          if (!in[vface_[q]]) {
            in[vface_[q]] = 1;
            faces.push_back(vface_[q]);
          }
      }
    if (4 * faces.size() > size_t(nf_)) return false;
  }
  // local dofs: free dofs of vertices whose faces are all in the patch
  std::vector<int> lid(3 * nv_, -1), dofs;
  for (int e : faces)
    for (int a = 0; a < 3; ++a) {
      const int v = tri_(e, a);
      if (lid[3 * v] != -1) continue;
      bool inside = true;
      for (int q = vface_start_[v]; q < vface_start_[v + 1] && inside; ++q) inside = in[vface_[q]];
      for (int k = 0; k < 3; ++k) {
        lid[3 * v + k] = -2;  // visited
        if (inside && fid_[3 * v + k] >= 0) {
          lid[3 * v + k] = int(dofs.size());
          dofs.push_back(3 * v + k);
        }
      }
    }
  const int n = int(dofs.size());
  if (n == 0) return false;
  const bool loads = L.point_loads.size() == 3 * nv_;
  // potential of the patch at X (faces and point loads of its dofs); residual and tangent optional
  auto patch = [&](const double* X, Eigen::VectorXd* r, Triplets* t) {
    double fi[9], fe[9], Pi = 0.0;
    Mat9 H;
    if (r) r->setZero(n);
    for (int e : faces) {
      Pi += element(e, X, L, lam, fi, fe, t ? &H : nullptr);
      int l[9];
      for (int a = 0; a < 3; ++a)
        for (int k = 0; k < 3; ++k) l[3 * a + k] = lid[3 * tri_(e, a) + k];
      for (int i = 0; i < 9; ++i) {
        if (l[i] < 0) continue;
        if (r) (*r)[l[i]] += fi[i] + fe[i];
        if (t)
          for (int j = 0; j < 9; ++j)
            if (l[j] >= 0) t->emplace_back(l[i], l[j], H(i, j));
      }
      if (t) {  // regulariser mu E R (solver.cpp, assemble_regulariser)
        const RestMetric<double>& m = metric_[e];
        const double w = mu * E_ * L.thickness[e] * m.A0;
        double B[3][3];
        regulariser_block(m, B);
        for (int A = 0; A < 3; ++A)
          for (int Bn = 0; Bn < 3; ++Bn)
            for (int k = 0; k < 3; ++k)
              if (l[3 * A + k] >= 0 && l[3 * Bn + k] >= 0) t->emplace_back(l[3 * A + k], l[3 * Bn + k], w * B[A][Bn]);
      }
    }
    if (loads)
      for (int i = 0; i < n; ++i) {
        Pi -= lam * L.point_loads[dofs[i]] * X[dofs[i]];
        if (r) (*r)[i] -= lam * L.point_loads[dofs[i]];
      }
    return Pi;
  };
  Eigen::VectorXd r;
  Triplets t;
  const double P0 = patch(x.data(), &r, &t);
  SpMat K(n, n);
  K.setFromTriplets(t.begin(), t.end());
  Eigen::SimplicialLDLT<SpMat> ldlt(K);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0)) return false;
  const Eigen::VectorXd d = -ldlt.solve(r);
  const double slope = r.dot(d);
  if (!d.allFinite() || !(slope < 0.0)) return false;
  Eigen::VectorXd xt = x;
  for (double alpha = 1.0; alpha > 1e-3; alpha *= 0.5) {
    for (int i = 0; i < n; ++i) xt[dofs[i]] = x[dofs[i]] + alpha * d[i];
    const double Pt = patch(xt.data(), nullptr, nullptr);
    if (std::isfinite(Pt) && Pt <= P0 + 1e-4 * alpha * slope) {
      // the iterate's evaluation (solver.cpp) updated on the faces around the moved vertices
      double fo[9], eo[9], fn[9], en[9];
      Mat9 Ho, Hn;
      for (int e : faces) {
        bool moved = false;
        for (int a = 0; a < 3 && !moved; ++a)
          for (int k = 0; k < 3; ++k) moved = moved || lid[3 * tri_(e, a) + k] >= 0;
        if (!moved) continue;
        int so = kTaut, sn = kTaut;
        const double po = element(e, x.data(), L, lam, fo, eo, &Ho, &so);
        const double pn = element(e, xt.data(), L, lam, fn, en, &Hn, &sn);
        Pi += pn - po;
        eabs += std::abs(pn) - std::abs(po);
        nontaut += (sn != kTaut) - (so != kTaut);
        after[e] = static_cast<signed char>(sn);
        for (int a = 0; a < 3; ++a)
          for (int k = 0; k < 3; ++k) {
            rint[3 * tri_(e, a) + k] += fn[3 * a + k] - fo[3 * a + k];
            rext[3 * tri_(e, a) + k] += en[3 * a + k] - eo[3 * a + k];
          }
        const int* p = &pos_[size_t(e) * 81];
        for (int c = 0; c < 9; ++c)
          for (int rr = 0; rr < 9; ++rr)
            if (p[rr * 9 + c] >= 0) kvals_[p[rr * 9 + c]] += Hn(rr, c) - Ho(rr, c);
      }
      if (loads) {  // point loads: rext is constant, the potential and |w| change
        double w0 = 0.0, dw = 0.0;
        for (int i = 0; i < 3 * nv_; ++i) w0 += lam * L.point_loads[i] * x[i];
        for (int i = 0; i < n; ++i) dw += lam * L.point_loads[dofs[i]] * (xt[dofs[i]] - x[dofs[i]]);
        Pi -= dw;
        eabs += std::abs(w0 + dw) - std::abs(w0);
      }
      x.swap(xt);
      return true;
    }
  }
  return false;
}

}  // namespace pneuform
