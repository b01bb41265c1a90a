#include "linalg/ldlt.hpp"

#include "linalg/supernodal.hpp"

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
  SupernodalLists lists(S);
  for (int s = 0; s < ns; ++s) {
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1;
    const int nsrow = S.lpi[s + 1] - S.lpi[s];
    double* Ls = lx + S.lpx[s];
    // updates L_d D_d L_d^T = L_d W_d^T from the descendants whose patterns reach the columns of s
    lists.update(S, s, Ls, [&](int d, int nsrow_d, int ndcol, int r0, int ndrow2, int ndrow1,
                               Eigen::Map<Eigen::MatrixXd>& C) {
      MapM Ld(lx + S.lpx[d], nsrow_d, ndcol, Eigen::OuterStride<>(nsrow_d));
      MapM Wd(wx + S.lpx[d], nsrow_d, ndcol, Eigen::OuterStride<>(nsrow_d));
      C.noalias() = Ld.middleRows(r0, ndrow2) * Wd.middleRows(r0, ndrow1).transpose();
    });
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
      lists.done(S, s, nscol);
    }
  }
  ok_ = true;
  return true;
}

void SparseBlockLDLT::solve_in_place(double* B, int nrhs) const {
  using MapC = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  if (!ok_) throw std::logic_error("ldlt: solve without a successful factorisation");
  const CholeskySymbolic& S = *sym_;
  const int ns = S.nsuper();
  RowMatrix X = gather(S, B, nrhs), T(S.max_nsrow, nrhs);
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
    RowMatrix Y(nscol, nrhs);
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
  scatter(S, X, B);
}

}  // namespace pneuform
