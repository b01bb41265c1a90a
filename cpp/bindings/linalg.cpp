// Bindings of the sparse factorisations (cpp/linalg/cholesky.hpp, cpp/linalg/ldlt.hpp).
#include <cstring>
#include <string>
#include <vector>

#include "bindings/common.hpp"
#include "linalg/cholesky.hpp"
#include "linalg/ldlt.hpp"

namespace pneuform_bindings {

// A sparse factor class F (SparseCholesky, SparseBlockLDLT: analyze, share_analysis, same_pattern,
// factorize, solve_in_place) with its constructor (like=), factorize(A) and solve(b).
template <class F>
py::class_<F> bind_factor(py::module_& m, const std::string& name, const char* doc) {
  using SpMat = typename F::SpMat;
  return py::class_<F>(m, name.c_str(), doc)
      .def(py::init([name](const SpMat& A, const F* like) {
             require(A.rows() == A.cols(), name + ": the matrix must be square, got " + std::to_string(A.rows()) +
                                               " x " + std::to_string(A.cols()));
             auto* c = new F();
             if (like && like->analyzed()) {
               if (!like->same_pattern(A)) {
                 delete c;
                 throw py::value_error(name + ": like= has another sparsity pattern");
               }
               c->share_analysis(*like);
             } else {
               py::gil_scoped_release release;
               c->analyze(A);
             }
             return c;
           }),
           py::arg("A"), py::kw_only(), py::arg("like") = nullptr)
      .def(
          "factorize",
          [name](F& c, const SpMat& A) {
            require(c.same_pattern(A), name + ".factorize: the sparsity pattern differs from the analysed one");
            py::gil_scoped_release release;
            return c.factorize(A.valuePtr());
          },
          py::arg("A"))
      .def(
          "solve",
          [name](const F& c, py::array_t<double, py::array::f_style | py::array::forcecast> b) {
            require(c.ok(), name + ".solve: no successful factorisation");
            require(b.ndim() == 1 || b.ndim() == 2, name + ".solve: b must have shape (n,) or (n, k)");
            require(b.shape(0) == c.rows(), name + ".solve: b has " + std::to_string(b.shape(0)) + " rows, the matrix " +
                                                std::to_string(c.rows()));
            const int k = b.ndim() == 2 ? int(b.shape(1)) : 1;
            std::vector<py::ssize_t> shape(b.shape(), b.shape() + b.ndim());
            py::array_t<double, py::array::f_style> x(shape);
            if (b.size() > 0) std::memcpy(x.mutable_data(), b.data(), sizeof(double) * size_t(b.size()));
            double* px = x.mutable_data();
            {
              py::gil_scoped_release release;
              if (k > 0) c.solve_in_place(px, k);
            }
            return x;
          },
          py::arg("b"))
      .def_property_readonly("ok", &F::ok)
      .def_property_readonly("n", &F::rows)
      .def_property_readonly("supernodes", [](const F& c) { return c.analyzed() ? c.symbolic().nsuper() : 0; });
}

void bind_linalg(py::module_& m) {
  bind_factor<SparseCholesky>(m, "SparseCholesky", R"doc(Sparse supernodal Cholesky factor A = P^T L L^T P of a
symmetric positive definite matrix (C++, cpp/cholesky.hpp).

SparseCholesky(A, *, like=None): symbolic analysis of the pattern of A (scipy.sparse, square;
only its lower triangle is read), or, with like=another SparseCholesky of the same pattern, a
share of that (immutable) analysis. No numeric factorisation yet.
factorize(A) -> bool: numeric factorisation of A's values; False if A is not positive definite
(a pivot <= 1e3 eps A_kk or not finite). ValueError if A's pattern (indptr, indices) differs from
the analysed one. solve(b): A^-1 b for b of shape (n,) or (n, k).)doc")
      .def_property_readonly("nnz_factor", &SparseCholesky::nnz_factor);
  bind_factor<SparseBlockLDLT>(m, "SparseBlockLDLT", R"doc(Sparse supernodal block LDL^T factor A = P^T L D L^T P of a
symmetric nonsingular (indefinite) matrix, D one dense LU-factorised block per supernode
(C++, cpp/linalg/ldlt.hpp). Dofs that must share a pivot block get consecutive columns of identical
pattern; check the residual of a solve.

SparseBlockLDLT(A, *, like=None): symbolic analysis of the pattern of A (scipy.sparse, square; only
its lower triangle is read), or a share of that of like. factorize(A) -> bool: numeric
factorisation; False if a pivot block is singular or an entry not finite. ValueError if A's
pattern differs from the analysed one. solve(b): A^-1 b for b of shape (n,) or (n, k).)doc");
}

}  // namespace pneuform_bindings
