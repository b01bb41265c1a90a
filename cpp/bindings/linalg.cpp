// Bindings of the sparse Cholesky (cpp/linalg/cholesky.hpp).
#include <cstring>
#include <vector>

#include "bindings/common.hpp"
#include "linalg/cholesky.hpp"
#include "linalg/ldlt.hpp"

namespace pneuform_bindings {

void bind_linalg(py::module_& m) {
  using SpMat = SparseCholesky::SpMat;
  py::class_<SparseCholesky>(m, "SparseCholesky", R"doc(Sparse supernodal Cholesky factor A = P^T L L^T P of a
symmetric positive definite matrix (C++, cpp/cholesky.hpp).

SparseCholesky(A, *, like=None): symbolic analysis of the pattern of A (scipy.sparse, square;
only its lower triangle is read), or, with like=another SparseCholesky of the same pattern, a
share of that (immutable) analysis. No numeric factorisation yet.
factorize(A) -> bool: numeric factorisation of A's values; False if A is not positive definite
(a pivot <= 1e3 eps A_kk or not finite). ValueError if A's pattern (indptr, indices) differs from
the analysed one. solve(b): A^-1 b for b of shape (n,) or (n, k).)doc")
      .def(py::init([](const SpMat& A, const SparseCholesky* like) {
             require(A.rows() == A.cols(), "SparseCholesky: the matrix must be square, got " +
                                               std::to_string(A.rows()) + " x " + std::to_string(A.cols()));
             auto* c = new SparseCholesky();
             if (like && like->analyzed()) {
               if (!like->same_pattern(A)) {
                 delete c;
                 throw py::value_error("SparseCholesky: like= has another sparsity pattern");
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
          [](SparseCholesky& c, const SpMat& A) {
            require(c.same_pattern(A), "SparseCholesky.factorize: the sparsity pattern differs from the analysed one");
            py::gil_scoped_release release;
            return c.factorize(A.valuePtr());
          },
          py::arg("A"))
      .def(
          "solve",
          [](const SparseCholesky& c, py::array_t<double, py::array::f_style | py::array::forcecast> b) {
            require(c.ok(), "SparseCholesky.solve: no successful factorisation");
            require(b.ndim() == 1 || b.ndim() == 2, "SparseCholesky.solve: b must have shape (n,) or (n, k)");
            require(b.shape(0) == c.rows(), "SparseCholesky.solve: b has " + std::to_string(b.shape(0)) +
                                                " rows, the matrix " + std::to_string(c.rows()));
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
      .def_property_readonly("ok", &SparseCholesky::ok)
      .def_property_readonly("n", &SparseCholesky::rows)
      .def_property_readonly("nnz_factor", &SparseCholesky::nnz_factor)
      .def_property_readonly("supernodes", [](const SparseCholesky& c) { return c.analyzed() ? c.symbolic().nsuper() : 0; });

  using LDLT = SparseBlockLDLT;
  py::class_<LDLT>(m, "SparseBlockLDLT", R"doc(Sparse supernodal block LDL^T factor A = P^T L D L^T P of a
symmetric nonsingular (indefinite) matrix, D one dense LU-factorised block per supernode
(C++, cpp/linalg/ldlt.hpp). Dofs that must share a pivot block get consecutive columns of identical
pattern; check the residual of a solve.

SparseBlockLDLT(A, *, like=None): symbolic analysis of the pattern of A (scipy.sparse, square; only
its lower triangle is read), or a share of that of like. factorize(A) -> bool: numeric
factorisation; False if a pivot block is singular or an entry not finite. ValueError if A's
pattern differs from the analysed one. solve(b): A^-1 b for b of shape (n,) or (n, k).)doc")
      .def(py::init([](const SpMat& A, const LDLT* like) {
             require(A.rows() == A.cols(), "SparseBlockLDLT: the matrix must be square, got " +
                                               std::to_string(A.rows()) + " x " + std::to_string(A.cols()));
             auto* c = new LDLT();
             if (like && like->analyzed()) {
               if (!like->same_pattern(A)) {
                 delete c;
                 throw py::value_error("SparseBlockLDLT: like= has another sparsity pattern");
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
          [](LDLT& c, const SpMat& A) {
            require(c.same_pattern(A), "SparseBlockLDLT.factorize: the sparsity pattern differs from the analysed one");
            py::gil_scoped_release release;
            return c.factorize(A.valuePtr());
          },
          py::arg("A"))
      .def(
          "solve",
          [](const LDLT& c, py::array_t<double, py::array::f_style | py::array::forcecast> b) {
            require(c.ok(), "SparseBlockLDLT.solve: no successful factorisation");
            require(b.ndim() == 1 || b.ndim() == 2, "SparseBlockLDLT.solve: b must have shape (n,) or (n, k)");
            require(b.shape(0) == c.rows(), "SparseBlockLDLT.solve: b has " + std::to_string(b.shape(0)) +
                                                " rows, the matrix " + std::to_string(c.rows()));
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
      .def_property_readonly("ok", &LDLT::ok)
      .def_property_readonly("n", &LDLT::rows)
      .def_property_readonly("supernodes", [](const LDLT& c) { return c.analyzed() ? c.symbolic().nsuper() : 0; });
}

}  // namespace pneuform_bindings
