// Bindings of the membrane model: loads, model evaluations, solver, adjoint (cpp/core/).
#include <optional>

#include "bindings/common.hpp"

namespace pneuform_bindings {

namespace {

using RowMatX2i = Eigen::Matrix<int, Eigen::Dynamic, 2, Eigen::RowMajor>;

// Cable design values: one EA (N) and one rest length (m) per cable, positive and finite.
void check_cable_loads(const Model& m, const Loads& L) {
  const int nc = m.num_cables();
  require(L.cable_EA.size() == nc, "cable_EA must have one value per cable (" + std::to_string(nc) + "), got " +
                                       std::to_string(L.cable_EA.size()));
  require(L.cable_rest_length.size() == nc, "cable_rest_length must have one value per cable (" +
                                                std::to_string(nc) + "), got " +
                                                std::to_string(L.cable_rest_length.size()));
  for (int c = 0; c < nc; ++c) {
    require(std::isfinite(L.cable_EA[c]) && L.cable_EA[c] > 0,
            "cable_EA of cable " + std::to_string(c) + " must be positive and finite (N), got " +
                std::to_string(L.cable_EA[c]));
    require(std::isfinite(L.cable_rest_length[c]) && L.cable_rest_length[c] > 0,
            "cable_rest_length of cable " + std::to_string(c) + " must be positive and finite (m), got " +
                std::to_string(L.cable_rest_length[c]));
  }
}

// Cable connectivity: vertex pairs in range, two distinct vertices.
void check_cables(const RowMatX2i& cables, int n) {
  for (int c = 0; c < cables.rows(); ++c) {
    for (int a = 0; a < 2; ++a)
      require(cables(c, a) >= 0 && cables(c, a) < n,
              "cables[" + std::to_string(c) + "][" + std::to_string(a) + "] = " + std::to_string(cables(c, a)) +
                  " is out of range 0.." + std::to_string(n - 1));
    require(cables(c, 0) != cables(c, 1),
            "cables[" + std::to_string(c) + "] joins vertex " + std::to_string(cables(c, 0)) + " to itself");
  }
}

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
  check_cable_loads(m, L);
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

void bind_model(py::module_& m) {
  py::class_<Loads>(m, "Loads")
      .def(py::init([](const Eigen::VectorXd& thickness, double pressure, double area_load, double membrane_density,
                       double gravity, const RowMatX3d& point_loads, bool follower,
                       const std::optional<Eigen::VectorXd>& cable_EA,
                       const std::optional<Eigen::VectorXd>& cable_rest_length) {
             Loads L;
             if (cable_EA) L.cable_EA = *cable_EA;
             if (cable_rest_length) L.cable_rest_length = *cable_rest_length;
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
           py::arg("follower") = false, py::arg("cable_EA") = py::none(), py::arg("cable_rest_length") = py::none())
      .def_property_readonly("conservative", &Loads::conservative);

  py::class_<Model>(m, "Model")
      .def(py::init([](const RowMatX3d& rest, const RowMatX3i& triangles,
                       Eigen::Matrix<bool, Eigen::Dynamic, 3, Eigen::RowMajor> fixed, double E, double nu,
                       bool wrinkling, const std::optional<RowMatX2i>& cables) {
             const int n = int(rest.rows());
             require(n > 0, "rest_vertices is empty");
             require(rest.allFinite(), "rest_vertices contains NaN or inf");
             const RowMatX2i cab = cables ? *cables : RowMatX2i(0, 2);
             require(triangles.rows() > 0 || cab.rows() > 0, "the model has neither triangles nor cables");
             check_cables(cab, n);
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
             return new Model(rest, triangles, fd, E, nu, wrinkling, Eigen::MatrixX2i(cab));
           }),
           py::arg("rest_vertices"), py::arg("triangles"), py::arg("fixed_dofs"), py::arg("E"), py::arg("nu"),
           py::arg("wrinkling") = false, py::arg("cables") = py::none())
      .def_property_readonly("wrinkling", &Model::wrinkling)
      .def_property_readonly("num_cables", &Model::num_cables)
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
      .def("pullback", [](const Model& M, const RowMatX3d& x, const Loads& L, const Eigen::VectorXd& lam) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        require(lam.size() == 3 * M.num_vertices(), "lam must have 3n entries");
        require(lam.allFinite(), "lam contains NaN or inf");
        Pullback p = M.pullback(flat(x), L, lam);
        return py::make_tuple(p.thickness, unflat(p.rest), p.pressure, p.cable_EA, p.cable_rest_length);
      })
      .def("sens_area_load", [](const Model& M, const RowMatX3d& x) {
        check_rows(x, M.num_vertices(), "x");
        return M.sens_area_load(flat(x));
      })
      .def("sens_cable_EA", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return triplets(M.sens_cable_EA(flat(x), L));
      })
      .def("sens_cable_rest_length", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return triplets(M.sens_cable_rest_length(flat(x), L));
      })
      .def("cable_forces", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return M.cable_forces(flat(x), L);
      })
      .def("cable_state", [](const Model& M, const RowMatX3d& x, const Loads& L) {
        check_rows(x, M.num_vertices(), "x");
        check_loads(M, L);
        return M.cable_state(flat(x), L);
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
          "taut_penalty",
          [](const Model& M, const RowMatX3d& x, double pretension, double delta) {
            check_rows(x, M.num_vertices(), "x");
            require(std::isfinite(pretension) && pretension >= 0.0, "pretension must be finite and >= 0 (Pa)");
            require(std::isfinite(delta) && delta > 0.0, "delta must be finite and positive");
            Eigen::VectorXd gx, grest;
            const double phi = M.taut_penalty(flat(x), pretension, delta, gx, grest);
            return py::make_tuple(phi, unflat(gx), unflat(grest));
          },
          py::arg("x"), py::arg("pretension"), py::arg("delta") = 1e-6)
      .def("tension_state", [](const Model& M, const RowMatX3d& x) {
        check_rows(x, M.num_vertices(), "x");
        Eigen::VectorXi state;
        RowMatX3d dir;
        M.tension_state(flat(x), state, dir);
        return py::make_tuple(state, dir);
      })
      .def(
          "solve",
          [](Model& M, const RowMatX3d& x0, const RowMatX3d& xfix, const Loads& L, double tol, int maxiter,
             bool load_stepping, bool chord, bool local) {
            check_rows(x0, M.num_vertices(), "x0");
            check_rows(xfix, M.num_vertices(), "fixed_positions");
            check_loads(M, L);
            require(tol > 0, "tol must be positive");
            require(maxiter > 0, "maxiter must be positive");
            SolveOptions o;
            o.tol = tol;
            o.maxiter = maxiter;
            o.load_stepping = load_stepping;
            o.chord = chord;
            o.local = local;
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
            d["chord_steps"] = st.chord_steps;
            d["local_steps"] = st.local_steps;
            d["mu_history"] = st.mu_history;
            d["time_assembly"] = st.t_assembly;
            d["time_factorization"] = st.t_factorization;
            d["time_solve"] = st.t_solve;
            d["time_total"] = st.t_total;
            d["predictor"] = st.predictor;
            return py::make_tuple(unflat(x), d);
          },
          py::arg("x0"), py::arg("fixed_positions"), py::arg("loads"), py::kw_only(), py::arg("tol") = 1e-10,
          py::arg("maxiter") = 50, py::arg("load_stepping") = true, py::arg("chord") = true,
          py::arg("local") = true)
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

}  // namespace pneuform_bindings
