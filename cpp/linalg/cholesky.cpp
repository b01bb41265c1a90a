#include "cholesky.hpp"

#include "linalg/supernodal.hpp"

#include <Eigen/Cholesky>
#include <Eigen/OrderingMethods>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace pneuform {

namespace {

// Pattern of the permuted matrix, column-compressed: "upper" (column j holds the rows i < j)
// or "lower" (column j holds the rows i >= j). Built from the lower triangle of the input.
struct Pattern {
  std::vector<int> p, i;
};

Pattern permuted(int n, const int* Ap, const int* Ai, const std::vector<int>& iperm, bool upper) {
  Pattern P;
  P.p.assign(n + 1, 0);
  for (int j = 0; j < n; ++j)
    for (int q = Ap[j]; q < Ap[j + 1]; ++q) {
      const int i = Ai[q];
      if (i < j) continue;
      const int a = iperm[i], b = iperm[j], r = std::max(a, b), c = std::min(a, b);
      if (upper && c < r) ++P.p[r + 1];
      if (!upper) ++P.p[c + 1];
    }
  for (int j = 0; j < n; ++j) P.p[j + 1] += P.p[j];
  P.i.resize(P.p[n]);
  std::vector<int> w(P.p.begin(), P.p.end() - 1);
  for (int j = 0; j < n; ++j)
    for (int q = Ap[j]; q < Ap[j + 1]; ++q) {
      const int i = Ai[q];
      if (i < j) continue;
      const int a = iperm[i], b = iperm[j], r = std::max(a, b), c = std::min(a, b);
      if (upper && c < r) P.i[w[r]++] = c;
      if (!upper) P.i[w[c]++] = r;
    }
  return P;
}

// Elimination tree of the matrix whose upper triangle is U (Liu's algorithm, path compression).
std::vector<int> etree(int n, const Pattern& U) {
  std::vector<int> parent(n, -1), anc(n, -1);
  for (int k = 0; k < n; ++k)
    for (int q = U.p[k]; q < U.p[k + 1]; ++q)
      for (int i = U.i[q]; i != -1 && i < k;) {
        const int next = anc[i];
        anc[i] = k;
        if (next == -1) parent[i] = k;
        i = next;
      }
  return parent;
}

// Postorder of a forest (depth first, children in increasing order).
std::vector<int> postorder(const std::vector<int>& parent) {
  const int n = int(parent.size());
  std::vector<int> head(n, -1), next(n, -1), stack(n), post(n);
  for (int j = n - 1; j >= 0; --j)
    if (parent[j] != -1) {
      next[j] = head[parent[j]];
      head[parent[j]] = j;
    }
  int k = 0;
  for (int j = 0; j < n; ++j) {
    if (parent[j] != -1) continue;
    int top = 0;
    stack[0] = j;
    while (top >= 0) {
      const int p = stack[top], i = head[p];
      if (i == -1) {
        --top;
        post[k++] = p;
      } else {
        head[p] = next[i];
        stack[++top] = i;
      }
    }
  }
  return post;
}

}  // namespace

bool CholeskySymbolic::same_pattern(int m, const int* Ap, const int* Ai) const {
  if (m != n || Ap[m] != ap[n]) return false;
  return std::memcmp(Ap, ap.data(), sizeof(int) * (n + 1)) == 0 &&
         std::memcmp(Ai, ai.data(), sizeof(int) * size_t(ap[n])) == 0;
}

std::shared_ptr<const CholeskySymbolic> cholesky_analyze(int n, const int* Ap, const int* Ai) {
  if (n < 0) throw std::invalid_argument("cholesky: negative matrix size");
  auto S = std::make_shared<CholeskySymbolic>();
  S->n = n;
  const int nnz = n > 0 ? Ap[n] : 0;
  S->ap.assign(Ap, Ap + n + 1);
  S->ai.assign(Ai, Ai + nnz);
  for (int j = 0; j < n; ++j) {
    if (Ap[j + 1] < Ap[j]) throw std::invalid_argument("cholesky: column pointers are not increasing");
    for (int q = Ap[j]; q < Ap[j + 1]; ++q)
      if (Ai[q] < 0 || Ai[q] >= n)
        throw std::invalid_argument("cholesky: row index " + std::to_string(Ai[q]) + " out of range");
  }
  S->super.assign(1, 0);
  S->lpi.assign(1, 0);
  S->lpx.assign(1, 0);
  S->amap.assign(nnz, -1);
  if (n == 0) return S;

  // 1. fill-reducing order: AMD on the full symmetric pattern (with the diagonal), after merging
  //    consecutive columns with identical patterns (the dofs of an FEM node) into one vertex
  std::vector<int> perm0(n);
  {
    std::vector<int> fp(n + 1, 0), fi;  // full pattern, sorted columns without duplicates
    for (int j = 0; j < n; ++j) {
      ++fp[j + 1];
      for (int q = Ap[j]; q < Ap[j + 1]; ++q)
        if (Ai[q] > j) {
          ++fp[j + 1];
          ++fp[Ai[q] + 1];
        }
    }
    for (int j = 0; j < n; ++j) fp[j + 1] += fp[j];
    fi.resize(fp[n]);
    {
      std::vector<int> w(fp.begin(), fp.end() - 1);
      for (int j = 0; j < n; ++j) {
        fi[w[j]++] = j;
        for (int q = Ap[j]; q < Ap[j + 1]; ++q)
          if (Ai[q] > j) {
            fi[w[j]++] = Ai[q];
            fi[w[Ai[q]]++] = j;
          }
      }
      int m = 0;
      for (int j = 0, start = 0; j < n; ++j) {
        const int stop = fp[j + 1];
        std::sort(fi.begin() + start, fi.begin() + stop);
        const int end = int(std::unique(fi.begin() + start, fi.begin() + stop) - fi.begin());
        for (int q = start; q < end; ++q) fi[m++] = fi[q];
        start = stop;
        fp[j + 1] = m;
      }
      fi.resize(m);
    }
    const int* cp = fp.data();
    const int* ci = fi.data();
    std::vector<int> gstart(1, 0), group(n, 0);
    for (int j = 1; j < n; ++j) {
      const bool same = cp[j + 1] - cp[j] == cp[j] - cp[j - 1] &&
                        std::memcmp(ci + cp[j], ci + cp[j - 1], sizeof(int) * size_t(cp[j] - cp[j - 1])) == 0;
      if (!same) gstart.push_back(j);
      group[j] = int(gstart.size()) - 1;
    }
    const int ng = int(gstart.size());
    gstart.push_back(n);
    Eigen::SparseMatrix<double, Eigen::ColMajor, int> C(ng, ng);
    if (ng < n) {
      std::vector<Eigen::Triplet<double>> t;
      for (int g = 0; g < ng; ++g)
        for (int q = cp[gstart[g]]; q < cp[gstart[g] + 1]; ++q) t.emplace_back(group[ci[q]], g, 1.0);
      C.setFromTriplets(t.begin(), t.end());
    } else {
      C.resizeNonZeros(int(fi.size()));
      std::copy(fp.begin(), fp.end(), C.outerIndexPtr());
      std::copy(fi.begin(), fi.end(), C.innerIndexPtr());
    }
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P;
    Eigen::internal::minimum_degree_ordering(C, P);
    for (int k = 0, g = 0; g < ng; ++g)
      for (int j = gstart[P.indices()[g]]; j < gstart[P.indices()[g] + 1]; ++j) perm0[k++] = j;
  }
  // 2. elimination tree of the ordered matrix, its postorder folded into the order
  std::vector<int> iperm(n);
  for (int k = 0; k < n; ++k) iperm[perm0[k]] = k;
  std::vector<int> post = postorder(etree(n, permuted(n, Ap, Ai, iperm, true)));
  S->perm.resize(n);
  for (int k = 0; k < n; ++k) S->perm[k] = perm0[post[k]];
  for (int k = 0; k < n; ++k) iperm[S->perm[k]] = k;
  const Pattern U = permuted(n, Ap, Ai, iperm, true);
  const std::vector<int> parent = etree(n, U);
  // 3. column counts (row subtrees: row k of L is the union of the tree paths from A(i<k, k) to k)
  std::vector<int> cc(n, 0), mark(n, -1);
  for (int k = 0; k < n; ++k) {
    mark[k] = k;
    ++cc[k];
    for (int q = U.p[k]; q < U.p[k + 1]; ++q)
      for (int i = U.i[q]; mark[i] != k; i = parent[i]) {
        ++cc[i];
        mark[i] = k;
      }
  }
  for (int j = 0; j < n; ++j) S->nnz_exact += cc[j];
  // 4. fundamental supernodes (chains j-1 -> j with nested patterns, j with one child)
  std::vector<int> nchild(n, 0);
  for (int j = 0; j < n; ++j)
    if (parent[j] != -1) ++nchild[parent[j]];
  std::vector<int> fs(1, 0);
  for (int j = 1; j < n; ++j)
    if (!(parent[j - 1] == j && cc[j - 1] == cc[j] + 1 && nchild[j] == 1)) fs.push_back(j);
  fs.push_back(n);
  const int nfs = int(fs.size()) - 1;
  std::vector<int> fmap(n), fparent(nfs, -1);
  for (int s = 0; s < nfs; ++s)
    for (int j = fs[s]; j < fs[s + 1]; ++j) fmap[j] = s;
  for (int s = 0; s < nfs; ++s)
    if (parent[fs[s + 1] - 1] != -1) fparent[s] = fmap[parent[fs[s + 1] - 1]];
  // 5. relaxed amalgamation (CHOLMOD's defaults): merge a supernode into its parent when that
  //    is the next one and the explicit zeros it adds are few
  const int nrelax[3] = {4, 16, 48};
  const double zrelax[3] = {0.8, 0.1, 0.05};
  std::vector<int> nscol(nfs), merged(nfs, -1);
  std::vector<double> snz(nfs), zeros(nfs, 0.0);
  for (int s = 0; s < nfs; ++s) {
    nscol[s] = fs[s + 1] - fs[s];
    snz[s] = cc[fs[s]];
  }
  for (int s = nfs - 2; s >= 0; --s) {
    if (fparent[s] == -1) continue;
    int sp = fparent[s];
    while (merged[sp] != -1) sp = merged[sp];
    for (int ss = fparent[s]; merged[ss] != -1;) {
      const int nx = merged[ss];
      merged[ss] = sp;
      ss = nx;
    }
    if (sp != s + 1) continue;
    const double n0 = nscol[s], n1 = nscol[s + 1], ns = n0 + n1;
    const double newzeros = n0 * (snz[s + 1] + n0 - snz[s]);
    bool merge = ns <= nrelax[0] || newzeros == 0.0;
    if (!merge) {
      const double totsize = ns * (ns + 1) / 2 + ns * (snz[s + 1] - n1);
      const double z = (newzeros + zeros[s + 1]) / totsize;
      merge = (ns <= nrelax[1] && z < zrelax[0]) || (ns <= nrelax[2] && z < zrelax[1]) || z < zrelax[2];
    }
    if (merge) {
      zeros[s] = zeros[s + 1] + newzeros;
      merged[s + 1] = s;
      snz[s] = n0 + snz[s + 1];
      nscol[s] += nscol[s + 1];
    }
  }
  for (int s = 0; s < nfs; ++s)
    if (merged[s] == -1) S->super.push_back(fs[s] + nscol[s]);
  const int ns = S->nsuper();
  S->supermap.resize(n);
  for (int s = 0; s < ns; ++s)
    for (int j = S->super[s]; j < S->super[s + 1]; ++j) S->supermap[j] = s;
  // 6. row patterns: own columns, rows of A below them, and the patterns of the child supernodes
  std::vector<int> chead(ns, -1), cnext(ns, -1);
  for (int s = ns - 1; s >= 0; --s) {
    const int p = parent[S->super[s + 1] - 1];
    if (p != -1) {
      const int t = S->supermap[p];
      cnext[s] = chead[t];
      chead[t] = s;
    }
  }
  const Pattern Lo = permuted(n, Ap, Ai, iperm, false);
  std::fill(mark.begin(), mark.end(), -1);
  std::vector<int> rows;
  int max_nscol = 0;
  for (int s = 0; s < ns; ++s) {
    const int k1 = S->super[s], k2 = S->super[s + 1];
    rows.clear();
    for (int k = k1; k < k2; ++k) {
      rows.push_back(k);
      mark[k] = s;
    }
    for (int j = k1; j < k2; ++j)
      for (int q = Lo.p[j]; q < Lo.p[j + 1]; ++q)
        if (mark[Lo.i[q]] != s) {
          mark[Lo.i[q]] = s;
          rows.push_back(Lo.i[q]);
        }
    for (int c = chead[s]; c != -1; c = cnext[c]) {
      const int c0 = S->lpi[c] + (S->super[c + 1] - S->super[c]);
      for (int q = c0; q < S->lpi[c + 1]; ++q)
        if (mark[S->ls[q]] != s) {
          mark[S->ls[q]] = s;
          rows.push_back(S->ls[q]);
        }
    }
    std::sort(rows.begin() + (k2 - k1), rows.end());
    S->ls.insert(S->ls.end(), rows.begin(), rows.end());
    S->lpi.push_back(int(S->ls.size()));
    const std::int64_t nsr = std::int64_t(rows.size()), nsc = k2 - k1;
    S->lpx.push_back(S->lpx.back() + nsr * nsc);
    S->nnz_l += nsr * nsc - nsc * (nsc - 1) / 2;
    S->max_nsrow = std::max(S->max_nsrow, int(nsr));
    max_nscol = std::max(max_nscol, int(nsc));
  }
  for (int s = 0; s < ns; ++s) {
    const std::int64_t m = (S->lpi[s + 1] - S->lpi[s]) - (S->super[s + 1] - S->super[s]);
    S->cmax = std::max(S->cmax, m * std::min<std::int64_t>(m, max_nscol));
  }
  // 7. position of every (lower) entry of A in the supernodal values
  for (int j = 0; j < n; ++j)
    for (int q = Ap[j]; q < Ap[j + 1]; ++q) {
      const int i = Ai[q];
      if (i < j) continue;
      const int a = iperm[i], b = iperm[j], r = std::max(a, b), c = std::min(a, b);
      const int s = S->supermap[c], k1 = S->super[s], nsc = S->super[s + 1] - k1;
      const int* first = S->ls.data() + S->lpi[s];
      const int nsr = S->lpi[s + 1] - S->lpi[s];
      const int pos = r < k1 + nsc ? r - k1 : int(std::lower_bound(first + nsc, first + nsr, r) - first);
      S->amap[q] = S->lpx[s] + std::int64_t(c - k1) * nsr + pos;
    }
  return S;
}

void SparseCholesky::analyze(const SpMat& A) {
  if (!A.isCompressed()) throw std::invalid_argument("cholesky: the matrix must be compressed");
  if (A.rows() != A.cols()) throw std::invalid_argument("cholesky: the matrix must be square");
  analyze(int(A.cols()), A.outerIndexPtr(), A.innerIndexPtr());
}

void SparseCholesky::analyze(int n, const int* Ap, const int* Ai) {
  sym_ = cholesky_analyze(n, Ap, Ai);
  ok_ = false;
}

bool SparseCholesky::same_pattern(const SpMat& A) const {
  return sym_ && A.isCompressed() && A.rows() == A.cols() &&
         sym_->same_pattern(int(A.cols()), A.outerIndexPtr(), A.innerIndexPtr());
}

bool SparseCholesky::factorize(const double* Ax) {
  using MapM = Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  if (!sym_) throw std::logic_error("cholesky: factorize before analyze");
  const CholeskySymbolic& S = *sym_;
  ok_ = false;
  const int ns = S.nsuper();
  lx_.assign(size_t(S.lpx.back()), 0.0);
  double* lx = lx_.data();
  for (size_t q = 0; q < S.amap.size(); ++q)
    if (S.amap[q] >= 0) lx[S.amap[q]] += Ax[q];
  SupernodalLists lists(S);
  std::vector<double> diag(S.max_nsrow);
  for (int s = 0; s < ns; ++s) {
    const int nscol = S.super[s + 1] - S.super[s];
    const int nsrow = S.lpi[s + 1] - S.lpi[s];
    double* Ls = lx + S.lpx[s];
    for (int k = 0; k < nscol; ++k) diag[k] = Ls[std::int64_t(k) * nsrow + k];
    // updates L_d L_d^T from the descendants whose patterns reach the columns of s
    lists.update(S, s, Ls, [&](int d, int nsrow_d, int ndcol, int r0, int ndrow2, int ndrow1,
                               Eigen::Map<Eigen::MatrixXd>& C) {
      MapM Ld(lx + S.lpx[d], nsrow_d, ndcol, Eigen::OuterStride<>(nsrow_d));
      C.noalias() = Ld.middleRows(r0, ndrow2) * Ld.middleRows(r0, ndrow1).transpose();
    });
    MapM Lsm(Ls, nsrow, nscol, Eigen::OuterStride<>(nsrow));
    Eigen::Ref<Eigen::MatrixXd> D = Lsm.topLeftCorner(nscol, nscol);
    if (Eigen::internal::llt_inplace<double, Eigen::Lower>::blocked(D) >= 0) return false;
    for (int k = 0; k < nscol; ++k) {
      const double l = D(k, k);
      if (!(std::isfinite(l) && l * l > kPivotTol * diag[k])) return false;
    }
    if (nsrow > nscol) {
      auto B = Lsm.bottomRows(nsrow - nscol);
      D.transpose().triangularView<Eigen::Upper>().solveInPlace<Eigen::OnTheRight>(B);
      if (!B.allFinite()) return false;
      lists.done(S, s, nscol);
    }
  }
  ok_ = true;
  return true;
}

void SparseCholesky::solve_in_place(double* B, int nrhs) const {
  using MapC = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  if (!ok_) throw std::logic_error("cholesky: solve without a successful factorisation");
  const CholeskySymbolic& S = *sym_;
  const int ns = S.nsuper();
  RowMatrix X = gather(S, B, nrhs), T(S.max_nsrow, nrhs);
  const int* ls = S.ls.data();
  for (int s = 0; s < ns; ++s) {  // L y = P b
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1, psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    const int m = nsrow - nscol;
    MapC L(lx_.data() + S.lpx[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    auto Xs = X.middleRows(k1, nscol);
    L.topRows(nscol).triangularView<Eigen::Lower>().solveInPlace(Xs);
    if (m > 0) {
      auto Tm = T.topRows(m);
      Tm.noalias() = L.bottomRows(m) * Xs;
      for (int i = 0; i < m; ++i) X.row(ls[psi + nscol + i]) -= Tm.row(i);
    }
  }
  for (int s = ns - 1; s >= 0; --s) {  // L^T z = y
    const int k1 = S.super[s], nscol = S.super[s + 1] - k1, psi = S.lpi[s], nsrow = S.lpi[s + 1] - psi;
    const int m = nsrow - nscol;
    MapC L(lx_.data() + S.lpx[s], nsrow, nscol, Eigen::OuterStride<>(nsrow));
    auto Xs = X.middleRows(k1, nscol);
    if (m > 0) {
      auto Tm = T.topRows(m);
      for (int i = 0; i < m; ++i) Tm.row(i) = X.row(ls[psi + nscol + i]);
      Xs.noalias() -= L.bottomRows(m).transpose() * Tm;
    }
    L.topRows(nscol).transpose().triangularView<Eigen::Upper>().solveInPlace(Xs);
  }
  scatter(S, X, B);
}

Eigen::VectorXd SparseCholesky::solve(const Eigen::VectorXd& b) const {
  if (b.size() != rows()) throw std::invalid_argument("cholesky: right-hand side has the wrong size");
  Eigen::VectorXd x = b;
  solve_in_place(x.data(), 1);
  return x;
}

}  // namespace pneuform
