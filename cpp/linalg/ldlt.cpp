#include "linalg/ldlt.hpp"

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

namespace pneuform {

void SparseBlockLDLT::analyze(const SpMat& A) {
  if (!A.isCompressed()) throw std::invalid_argument("ldlt: the matrix must be compressed");
  if (A.rows() != A.cols()) throw std::invalid_argument("ldlt: the matrix must be square");
  sym_ = cholesky_analyze(int(A.cols()), A.outerIndexPtr(), A.innerIndexPtr());
  ok_ = false;
}

bool SparseBlockLDLT::same_pattern(const SpMat& A) const {
  return sym_ && A.isCompressed() && A.rows() == A.cols() &&
         sym_->same_pattern(int(A.cols()), A.outerIndexPtr(), A.innerIndexPtr());
}

bool SparseBlockLDLT::factorize(const double* Ax) {
  using MapM = Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  if (!sym_) throw std::logic_error("ldlt: factorize before analyze");
  const CholeskySymbolic& S = *sym_;
  ok_ = false;
  const int n = S.n, ns = S.nsuper();
  lx_.assign(size_t(S.lpx.back()), 0.0);
  wx_.assign(size_t(S.lpx.back()), 0.0);
  piv_.assign(size_t(n), 0);
  double* lx = lx_.data();
  double* wx = wx_.data();
  for (size_t q = 0; q < S.amap.size(); ++q)
    if (S.amap[q] >= 0) {
      if (!std::isfinite(Ax[q])) return false;
      lx[S.amap[q]] += Ax[q];
    }
  std::vector<int> head(ns, -1), next(ns, -1), lpos(ns, 0), map(n), rel(S.max_nsrow);
  AlignedVector cbuf(size_t(std::max<std::int64_t>(S.cmax, 1)));
  const int* ls = S.ls.data();
  for (int s = 0; s < ns; ++s) {
    const int k1 = S.super[s], k2 = S.super[s + 1], nscol = k2 - k1;
    const int psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    double* Ls = lx + S.lpx[s];
    for (int k = 0; k < nsrow; ++k) map[ls[psi + k]] = k;
    // updates L_d D_d L_d^T = L_d W_d^T from the descendants whose patterns reach columns k1..k2-1
    for (int d = head[s], dnext; d != -1; d = dnext) {
      dnext = next[d];
      const int pdi = S.lpi[d], pdend = S.lpi[d + 1], nsrow_d = pdend - pdi;
      const int ndcol = S.super[d + 1] - S.super[d];
      const int p1 = pdi + lpos[d];
      int p2 = p1;
      while (p2 < pdend && ls[p2] < k2) ++p2;
      const int ndrow1 = p2 - p1, ndrow2 = pdend - p1;
      MapM Ld(lx + S.lpx[d], nsrow_d, ndcol, Eigen::OuterStride<>(nsrow_d));
      MapM Wd(wx + S.lpx[d], nsrow_d, ndcol, Eigen::OuterStride<>(nsrow_d));
      Eigen::Map<Eigen::MatrixXd> C(cbuf.data(), ndrow2, ndrow1);
      C.noalias() = Ld.middleRows(p1 - pdi, ndrow2) * Wd.middleRows(p1 - pdi, ndrow1).transpose();
      for (int i = 0; i < ndrow2; ++i) rel[i] = map[ls[p1 + i]];
      for (int j = 0; j < ndrow1; ++j) {
        double* col = Ls + std::int64_t(rel[j]) * nsrow;
        const double* cj = cbuf.data() + std::int64_t(j) * ndrow2;
        for (int i = j; i < ndrow2; ++i) col[rel[i]] -= cj[i];
      }
      lpos[d] = p2 - pdi;
      if (p2 < pdend) {
        const int t = S.supermap[ls[p2]];
        next[d] = head[t];
        head[t] = d;
      }
    }
    MapM Lsm(Ls, nsrow, nscol, Eigen::OuterStride<>(nsrow));
    auto D = Lsm.topLeftCorner(nscol, nscol);
    for (int j = 1; j < nscol; ++j)  // the lower triangle holds D_s
      for (int i = 0; i < j; ++i) D(i, j) = D(j, i);
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(D);
    const double rc = lu.rcond();
    if (!(std::isfinite(rc) && rc > kRcondTol)) return false;
    D = lu.matrixLU();
    for (int k = 0; k < nscol; ++k) piv_[k1 + k] = lu.permutationP().indices()[k];
    if (nsrow > nscol) {
      auto B = Lsm.bottomRows(nsrow - nscol);
      MapM Ws(wx + S.lpx[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
      Ws.bottomRows(nsrow - nscol) = B;
      // L_s = W_s D_s^-1, i.e. L_s^T = D_s^-1 W_s^T (D_s symmetric)
      Eigen::MatrixXd T = lu.solve(Eigen::MatrixXd(B.transpose()));
      B = T.transpose();
      if (!B.allFinite()) return false;
      lpos[s] = nscol;
      const int t = S.supermap[ls[psi + nscol]];
      next[s] = head[t];
      head[t] = s;
    }
  }
  ok_ = true;
  return true;
}

void SparseBlockLDLT::solve_in_place(double* B, int nrhs) const {
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using MapC = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  if (!ok_) throw std::logic_error("ldlt: solve without a successful factorisation");
  const CholeskySymbolic& S = *sym_;
  const int n = S.n, ns = S.nsuper();
  RowMat X(n, nrhs), T(S.max_nsrow, nrhs);
  for (int c = 0; c < nrhs; ++c)
    for (int k = 0; k < n; ++k) X(k, c) = B[std::int64_t(c) * n + S.perm[k]];
  const int* ls = S.ls.data();
  for (int s = 0; s < ns; ++s) {  // L y = P b (identity diagonal blocks)
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1, psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    const int m = nsrow - nscol;
    if (m == 0) continue;
    MapC L(lx_.data() + S.lpx[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    auto Tm = T.topRows(m);
    Tm.noalias() = L.bottomRows(m) * X.middleRows(k1, nscol);
    for (int i = 0; i < m; ++i) X.row(ls[psi + nscol + i]) -= Tm.row(i);
  }
  for (int s = 0; s < ns; ++s) {  // D z = y, D_s = P_s^T L_s U_s
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1, nsrow = S.lpi[s + 1] - S.lpi[s];
    MapC LU(lx_.data() + S.lpx[s], nscol, nscol, Eigen::OuterStride<>(nsrow));
    auto Xs = X.middleRows(k1, nscol);
    RowMat Y(nscol, nrhs);
    for (int k = 0; k < nscol; ++k) Y.row(piv_[k1 + k]) = Xs.row(k);
    LU.triangularView<Eigen::UnitLower>().solveInPlace(Y);
    LU.triangularView<Eigen::Upper>().solveInPlace(Y);
    Xs = Y;
  }
  for (int s = ns - 1; s >= 0; --s) {  // L^T x = z
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1, psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    const int m = nsrow - nscol;
    if (m == 0) continue;
    MapC L(lx_.data() + S.lpx[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    auto Tm = T.topRows(m);
    for (int i = 0; i < m; ++i) Tm.row(i) = X.row(ls[psi + nscol + i]);
    X.middleRows(k1, nscol).noalias() -= L.bottomRows(m).transpose() * Tm;
  }
  for (int c = 0; c < nrhs; ++c)
    for (int k = 0; k < n; ++k) B[std::int64_t(c) * n + S.perm[k]] = X(k, c);
}

}  // namespace pneuform
