// Sparse supernodal Cholesky factorisation A = P^T L L^T P of a symmetric positive definite
// matrix. Plain C++/Eigen, no Python.
//
// Symbolic analysis (once per sparsity pattern, CholeskySymbolic): approximate minimum degree
// order (Eigen's AMD) of the graph of A with consecutive columns of identical pattern merged
// into one vertex (the dofs of an FEM node: AMD then orders the node graph, 9x fewer edges, same
// fill), elimination tree, postorder, column counts, fundamental supernodes with relaxed
// amalgamation (CHOLMOD's rules), the row pattern of every supernode and, for every entry of A,
// its position in the factor.
// Numeric factorisation (left-looking supernodal): each supernode, stored as a dense column-
// major block (rows = its pattern), receives the updates L_d L_d^T of the descendants that
// touch it (one dense GEMM per descendant, scattered through a relative row map), then a dense
// LLT of its diagonal block and a triangular solve for its off-diagonal rows.
// Failure (not positive definite) is reported: a pivot <= kPivotTol * A_kk (zero to working
// precision) or one that is not finite.
// Only the lower triangle of A is read (entries above the diagonal are ignored), so a full
// symmetric matrix or its lower triangle can be passed.
#pragma once
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/StdVector>

namespace pneuform {

// A vector of doubles aligned for Eigen's vectorised kernels (EIGEN_MAX_ALIGN_BYTES).
using AlignedVector = std::vector<double, Eigen::aligned_allocator<double>>;

struct CholeskySymbolic {
  int n = 0;
  std::vector<int> ap, ai;        // analysed pattern of A (CSC as given), for pattern checks
  std::vector<int> perm;          // perm[k]: original index of pivot k
  std::vector<int> super;         // nsuper + 1: first column of each supernode
  std::vector<int> supermap;      // column -> supernode
  std::vector<int> lpi;           // nsuper + 1: offsets of the row patterns in ls
  std::vector<int> ls;            // row patterns (permuted numbering; first the supernode's own columns)
  std::vector<std::int64_t> lpx;  // nsuper + 1: offsets of the dense blocks (nsrow x nscol) in the values
  std::vector<std::int64_t> amap; // nnz(A): position of each entry in the values, -1 above the diagonal
  std::int64_t nnz_l = 0;         // entries of the lower triangle of L (supernodal, incl. relaxed zeros)
  std::int64_t nnz_exact = 0;     // entries of the lower triangle of L (exact column counts)
  std::int64_t cmax = 0;          // size of the update workspace
  int max_nsrow = 0;

  int nsuper() const { return int(super.size()) - 1; }
  bool same_pattern(int n, const int* Ap, const int* Ai) const;
};

// Symbolic analysis of the n x n pattern (Ap, Ai) (CSC, row indices within a column need not be
// sorted; duplicates allowed). Throws std::invalid_argument on indices out of range.
std::shared_ptr<const CholeskySymbolic> cholesky_analyze(int n, const int* Ap, const int* Ai);

class SparseCholesky {
 public:
  using SpMat = Eigen::SparseMatrix<double>;
  static constexpr double kPivotTol = 1e3 * 2.220446049250313e-16;  // relative to the diagonal of A

  SparseCholesky() = default;
  // Analyse the pattern of A (symbolic only).
  void analyze(const SpMat& A);
  void analyze(int n, const int* Ap, const int* Ai);
  // Use the (immutable, shared) analysis of another factor of the same pattern.
  void share_analysis(const SparseCholesky& other) { sym_ = other.sym_; ok_ = false; }
  bool analyzed() const { return bool(sym_); }
  // Numeric factorisation of values Ax (in the order of the analysed pattern); false if A is not
  // positive definite. Callers with a new matrix check same_pattern() first.
  bool factorize(const double* Ax);
  bool ok() const { return ok_; }
  int rows() const { return sym_ ? sym_->n : 0; }
  std::int64_t nnz_factor() const { return sym_ ? sym_->nnz_l : 0; }
  const CholeskySymbolic& symbolic() const { return *sym_; }
  bool same_pattern(const SpMat& A) const;
  // Solve A X = B in place, B column-major n x nrhs. Requires ok().
  void solve_in_place(double* B, int nrhs) const;
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const;

 private:
  std::shared_ptr<const CholeskySymbolic> sym_;
  // Aligned storage: the vectorised dense kernels then sum in the same order on every run
  // (with malloc's 16-byte alignment their scalar head depends on the address: results
  // differed in the last bit between runs).
  AlignedVector lx_;
  bool ok_ = false;
};

}  // namespace pneuform
