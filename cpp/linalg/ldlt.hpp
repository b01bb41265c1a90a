// Sparse supernodal block LDL^T factorisation A = P^T L D L^T P of a symmetric, nonsingular,
// possibly indefinite matrix (a saddle point system). Plain C++/Eigen, no Python.
//
// The symbolic analysis is the Cholesky one (cholesky.hpp: AMD on the graph with consecutive
// columns of identical pattern merged, supernodes). L has identity diagonal blocks; D is block
// diagonal with one dense block per supernode, factorised by LU with partial pivoting. Nothing is
// pivoted across supernodes, so the analysis fixes the fill; stability comes from the pivot blocks:
// give the dofs that must be eliminated together (e.g. the state and the multiplier of one vertex,
// whose own block alone can be singular) consecutive columns of identical pattern (explicit zeros
// complete the pattern), then they share a supernode and so a pivot block. Callers check the
// residual of a solve (a pivot block can still be ill-conditioned).
// Numeric factorisation (left-looking supernodal): each supernode receives the updates
// L_d D_d L_d^T of its descendants (one dense GEMM each, L_d times the kept panel W_d = L_d D_d),
// its diagonal block D_s is LU-factorised and its rows below become L_s = W_s D_s^-1.
// Only the lower triangle of A is read.
#pragma once
#include <memory>
#include <vector>

#include "linalg/cholesky.hpp"

namespace pneuform {

class SparseBlockLDLT {
 public:
  using SpMat = Eigen::SparseMatrix<double>;
  // A pivot block is singular when its reciprocal condition estimate is below this.
  static constexpr double kRcondTol = 1e-14;

  SparseBlockLDLT() = default;
  void analyze(const SpMat& A);
  void share_analysis(const SparseBlockLDLT& other) { sym_ = other.sym_; ok_ = false; }
  bool analyzed() const { return bool(sym_); }
  bool same_pattern(const SpMat& A) const;
  // Numeric factorisation of the values Ax (in the order of the analysed pattern); false if a
  // pivot block is singular or an entry is not finite.
  bool factorize(const double* Ax);
  bool ok() const { return ok_; }
  int rows() const { return sym_ ? sym_->n : 0; }
  const CholeskySymbolic& symbolic() const { return *sym_; }
  // Solve A X = B in place, B column-major n x nrhs. Requires ok().
  void solve_in_place(double* B, int nrhs) const;

 private:
  std::shared_ptr<const CholeskySymbolic> sym_;
  AlignedVector lx_;  // per supernode (nsrow x nscol): top the LU of D_s, below L_s
  AlignedVector wx_;  // per supernode (nsrow x nscol): below W_s = L_s D_s (top unused)
  std::vector<int> piv_;  // per column: row permutation of its supernode's LU (local indices)
  bool ok_ = false;
};

}  // namespace pneuform
