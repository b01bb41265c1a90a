// The left-looking supernodal loop shared by the Cholesky (cholesky.cpp) and the block LDL^T
// (ldlt.cpp): the lists of descendants that update a supernode, and the scatter of each update.
#pragma once
#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <vector>

#include "linalg/cholesky.hpp"

namespace pneuform {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The right-hand sides B (column-major n x nrhs) in pivot order, and back.
inline RowMatrix gather(const CholeskySymbolic& S, const double* B, int nrhs) {
  RowMatrix X(S.n, nrhs);
  for (int c = 0; c < nrhs; ++c)
    for (int k = 0; k < S.n; ++k) X(k, c) = B[std::int64_t(c) * S.n + S.perm[k]];
  return X;
}

inline void scatter(const CholeskySymbolic& S, const RowMatrix& X, double* B) {
  for (int c = 0; c < int(X.cols()); ++c)
    for (int k = 0; k < S.n; ++k) B[std::int64_t(c) * S.n + S.perm[k]] = X(k, c);
}

// Workspace of one numeric factorisation: head[t] lists (through next) the descendants whose
// next rows fall in supernode t, lpos[d] the first of those rows within d's pattern.
struct SupernodalLists {
  std::vector<int> head, next, lpos, map, rel;
  AlignedVector cbuf;
  explicit SupernodalLists(const CholeskySymbolic& S)
      : head(S.nsuper(), -1), next(S.nsuper(), -1), lpos(S.nsuper(), 0), map(S.n), rel(S.max_nsrow),
        cbuf(size_t(std::max<std::int64_t>(S.cmax, 1))) {}

  // Subtract from supernode s (its block Ls, nsrow x nscol, column-major) the update of every
  // descendant listed for it: product(d, rows of d, columns of d, first row, ndrow2, ndrow1, C)
  // writes the update C (ndrow2 x ndrow1) of d's rows from the first row on onto its rows in s's
  // columns; only the lower part of s's diagonal block is updated.
  template <class Product>
  void update(const CholeskySymbolic& S, int s, double* Ls, Product product) {
    const int k2 = S.super[s + 1], psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    const int* ls = S.ls.data();
    for (int k = 0; k < nsrow; ++k) map[ls[psi + k]] = k;
    for (int d = head[s], dnext; d != -1; d = dnext) {
      dnext = next[d];
      const int pdi = S.lpi[d], pdend = S.lpi[d + 1];
      const int p1 = pdi + lpos[d];
      int p2 = p1;
      while (p2 < pdend && ls[p2] < k2) ++p2;
      const int ndrow1 = p2 - p1, ndrow2 = pdend - p1;
      Eigen::Map<Eigen::MatrixXd> C(cbuf.data(), ndrow2, ndrow1);
      product(d, pdend - pdi, S.super[d + 1] - S.super[d], p1 - pdi, ndrow2, ndrow1, C);
      for (int i = 0; i < ndrow2; ++i) rel[i] = map[ls[p1 + i]];
      for (int j = 0; j < ndrow1; ++j) {
        double* col = Ls + std::int64_t(rel[j]) * nsrow;
        const double* cj = cbuf.data() + std::int64_t(j) * ndrow2;
        for (int i = j; i < ndrow2; ++i) col[rel[i]] -= cj[i];
      }
      lpos[d] = p2 - pdi;
      if (p2 < pdend) push(S.supermap[ls[p2]], d);
    }
  }

  // List the factorised supernode s (nscol columns, rows below them) for its first ancestor.
  void done(const CholeskySymbolic& S, int s, int nscol) {
    lpos[s] = nscol;
    push(S.supermap[S.ls[S.lpi[s] + nscol]], s);
  }

 private:
  void push(int t, int d) {
    next[d] = head[t];
    head[t] = d;
  }
};

}  // namespace pneuform
