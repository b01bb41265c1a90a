// Thin pybind11 layer over the C++ membrane core: converts arrays and checks shapes and index
// bounds at the boundary (bad input -> ValueError naming the argument).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <string>

#include "cholesky.hpp"
#include "membrane.hpp"
#include "model.hpp"

namespace py = pybind11;
using namespace pneuform;

namespace {

void require(bool ok, const std::string& msg) {
  if (!ok) throw py::value_error(msg);
}

void check_rows(const RowMatX3d& a, int n, const char* name) {
  require(a.rows() == n, std::string(name) + " must have shape (" + std::to_string(n) + ", 3), got (" +
                             std::to_string(a.rows()) + ", 3)");
  require(a.allFinite(), std::string(name) + " contains NaN or inf");
}

Eigen::VectorXd flat(const RowMatX3d& a) { return Eigen::Map<const Eigen::VectorXd>(a.data(), a.size()); }

RowMatX3d unflat(const Eigen::VectorXd& v) { return Eigen::Map<const RowMatX3d>(v.data(), v.size() / 3, 3); }

void check_loads(const Model& m, const Loads& L) {
  require(L.thickness.size() == m.num_faces(),
          "thickness must have one value per triangle (" + std::to_string(m.num_faces()) + "), got " +
              std::to_string(L.thickness.size()));
  for (int e = 0; e < L.thickness.size(); ++e)
    require(std::isfinite(L.thickness[e]) && L.thickness[e] > 0,
            "thickness of triangle " + std::to_string(e) + " must be positive and finite");
  require(std::isfinite(L.pressure), "pressure must be finite");
  require(std::isfinite(L.area_load), "area_load must be finite");
  require(std::isfinite(L.membrane_density) && L.membrane_density >= 0, "membrane_density must be >= 0");
  require(L.point_loads.size() == 0 || L.point_loads.size() == 3 * m.num_vertices(),
          "point_loads must have shape (n, 3)");
  require(L.point_loads.allFinite(), "point_loads contains NaN or inf");
}

py::tuple triplets(const Triplets& t) {
  Eigen::VectorXi r(t.size()), c(t.size());
  Eigen::VectorXd v(t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    r[i] = t[i].row();
    c[i] = t[i].col();
    v[i] = t[i].value();
  }
  return py::make_tuple(r, c, v);
}

}  // namespace

PYBIND11_MODULE(_membrane, m) {
  m.doc() = "Membrane FEM core of compas_pneuform (C++/Eigen): SVK CST triangles, loads, Newton solver.";
  m.def("core_version", &core_version);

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

  py::class_<Loads>(m, "Loads")
      .def(py::init([](const Eigen::VectorXd& thickness, double pressure, double area_load, double membrane_density,
                       double gravity, const RowMatX3d& point_loads, bool follower) {
             Loads L;
             L.thickness = thickness;
             L.pressure = pressure;
             L.area_load = area_load;
             L.membrane_density = membrane_density;
             L.gravity = gravity;
             if (point_loads.rows() > 0) L.point_loads = flat(point_loads);
             L.follower = follower;
             return L;
           }),
           py::kw_only(), py::arg("thickness"), py::arg("pressure") = 0.0, py::arg("area_load") = 0.0,
           py::arg("membrane_density") = 0.0, py::arg("gravity") = 9.81, py::arg("point_loads") = RowMatX3d(0, 3),
           py::arg("follower") = false)
      .def_property_readonly("conservative", &Loads::conservative);

  py::class_<Model>(m, "Model")
      .def(py::init([](const RowMatX3d& rest, const RowMatX3i& triangles,
                       Eigen::Matrix<bool, Eigen::Dynamic, 3, Eigen::RowMajor> fixed, double E, double nu) {
             const int n = int(rest.rows());
             require(n > 0, "rest_vertices is empty");
             require(rest.allFinite(), "rest_vertices contains NaN or inf");
             require(triangles.rows() > 0, "triangles is empty");
             for (int e = 0; e < triangles.rows(); ++e)
               for (int a = 0; a < 3; ++a)
                 require(triangles(e, a) >= 0 && triangles(e, a) < n,
                         "triangles[" + std::to_string(e) + "][" + std::to_string(a) + "] = " +
                             std::to_string(triangles(e, a)) + " is out of range 0.." + std::to_string(n - 1));
             require(fixed.rows() == n, "fixed_dofs must have shape (n, 3)");
             require(std::isfinite(E) && E > 0, "E must be positive");
             require(std::isfinite(nu) && nu > -1.0 && nu < 0.5, "nu must be in (-1, 0.5)");
             std::vector<char> fd(3 * n);
             for (int i = 0; i < n; ++i)
               for (int k = 0; k < 3; ++k) fd[3 * i + k] = fixed(i, k);
             return new Model(rest, triangles, fd, E, nu);
           }),
           py::arg("rest_vertices"), py::arg("triangles"), py::arg("fixed_dofs"), py::arg("E"), py::arg("nu"))
      .def_property_readonly("num_vertices", &Model::num_vertices)
      .def_property_readonly("num_faces", &Model::num_faces)
      .def_property_readonly("num_free", &Model::num_free)
      .def_property_readonly("rim_fixed", &Model::rim_fixed)
      .def("set_rest", [](Model& M, const RowMatX3d& rest) {
        check_rows(rest, M.num_vertices(), "rest_vertices");
        M.set_rest(rest);
      })
      .def("energy", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return M.energy(flat(x), L);
      })
      .def("residual", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return M.residual(flat(x), L);
      })
      .def("tangent", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return triplets(M.tangent(flat(x), L));
      })
      .def("sens_thickness", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return triplets(M.sens_thickness(flat(x), L));
      })
      .def("sens_rest", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return triplets(M.sens_rest(flat(x), L));
      })
      .def("sens_pressure", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        return M.sens_pressure(flat(x), L);
      })
      .def("sens_area_load", [](const Model& M, const RowMatX3d& x) {
        check_rows(x, M.num_vertices(), "x");
        return M.sens_area_load(flat(x));
      })
      .def("residual_floor", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return M.residual_floor(flat(x), L, 1.0);
      })
      .def("principal_stress", [](const Model& M, const RowMatX3d& x) {
        check_rows(x, M.num_vertices(), "x");
        return M.principal_stress(flat(x));
      })
      .def(
          "solve",
          [](Model& M, const RowMatX3d& x0, const RowMatX3d& xfix, const Loads& L, double tol, int maxiter,
             bool load_stepping) {
            check_rows(x0, M.num_vertices(), "x0");
            check_rows(xfix, M.num_vertices(), "fixed_positions");
            check_loads(M, L);
            require(tol > 0, "tol must be positive");
            require(maxiter > 0, "maxiter must be positive");
            SolveOptions o;
            o.tol = tol;
            o.maxiter = maxiter;
            o.load_stepping = load_stepping;
            Eigen::VectorXd x = flat(x0);
            SolveStats st;
            {
              py::gil_scoped_release release;
              st = M.solve(x, flat(xfix), L, o);
            }
            py::dict d;
            d["converged"] = st.converged;
            d["iterations"] = st.iterations;
            d["residual"] = st.residual;
            d["residual_history"] = st.residual_history;
            d["criterion"] = st.converged ? st.criterion : std::string("not converged");
            d["residual_floor"] = st.residual_floor;
            d["load_steps"] = st.load_steps;
            d["load_factor"] = st.load_factor;
            d["load_factors"] = st.load_factors;
            d["step_iterations"] = st.step_iterations;
            d["factorizations"] = st.factorizations;
            d["factor_nnz"] = st.factor_nnz;
            d["mu_history"] = st.mu_history;
            d["time_assembly"] = st.t_assembly;
            d["time_factorization"] = st.t_factorization;
            d["time_solve"] = st.t_solve;
            d["time_total"] = st.t_total;
            return py::make_tuple(unflat(x), d);
          },
          py::arg("x0"), py::arg("fixed_positions"), py::arg("loads"), py::kw_only(), py::arg("tol") = 1e-10,
          py::arg("maxiter") = 50, py::arg("load_stepping") = true)
      .def("adjoint", [](Model& M, const Eigen::VectorXd& rhs) {
        require(rhs.size() == 3 * M.num_vertices(), "rhs must have 3n entries");
        require(rhs.allFinite(), "rhs contains NaN or inf");
        try {
          return M.adjoint(rhs);
        } catch (const std::runtime_error& e) {
          throw py::value_error(e.what());
        }
      });
}
