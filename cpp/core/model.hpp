// Membrane model: mesh, rest metric, loads, assembly on a fixed sparsity pattern, Newton solver
// with load stepping, parameter sensitivities and adjoint solves. Plain Eigen. SI units.
#pragma once
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <string>
#include <vector>

#include "linalg/cholesky.hpp"
#include "cable.hpp"
#include "membrane.hpp"
#include "tension_field.hpp"

namespace pneuform {

using RowMatX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
using SpMat = Eigen::SparseMatrix<double>;
using Triplets = std::vector<Eigen::Triplet<double>>;

// Load parameters; every load is multiplied by the load factor lam of the solver.
struct Loads {
  Eigen::VectorXd thickness;    // (f) m
  double pressure = 0.0;        // Pa, follower, along the right-hand normal of the triangles
  double area_load = 0.0;       // N/m^2 of *current* area, along -z (concrete layer)
  double membrane_density = 0.0;  // kg/m^3, self-weight per rest volume, along -z
  double gravity = 9.81;        // m/s^2
  Eigen::VectorXd point_loads;  // (3n) N or empty
  bool follower = false;        // per-face follower pressure instead of the volume potential
  Eigen::VectorXd cable_EA;           // (m) N, axial stiffness per cable (empty when the model has none)
  Eigen::VectorXd cable_rest_length;  // (m) m, unstressed length per cable
  bool conservative() const { return !(follower && pressure != 0.0) && area_load == 0.0; }
};

struct SolveOptions {
  double tol = 1e-10;      // relative: max|r_free| <= tol * max(max|f_int|, max|f_ext|)
  int maxiter = 50;        // Newton iterations per load step
  bool load_stepping = true;
  double min_step = 1.0 / 1024.0;
  bool predictor = true;  // follower pressure: on failure, restart from the volume-potential solution (with load_stepping)
  bool chord = true;      // after a full Newton step, a chord step with the same factor (solver.cpp)
  bool local = true;      // after a full Newton step that changed face states, a local correction (patch.cpp)
};

struct SolveStats {
  bool converged = false;
  int iterations = 0, load_steps = 0, factorizations = 0;
  int chord_steps = 0;  // accepted chord steps (each within a Newton iteration, with its factor)
  int local_steps = 0;  // accepted local corrections of the tension-field front (patch.cpp)
  long factor_nnz = 0;  // entries of the Cholesky factor L (lower triangle, supernodal), 0 if none
  double residual = 0.0, load_factor = 0.0;
  // What accepted the last Newton solve: "tolerance" (max|r_free| <= tol * force scale) or
  // "round-off floor" (residual <= residual_floor, a worst-case bound, and a negligible Newton step).
  std::string criterion;
  double residual_floor = 0.0;  // round-off floor of max|r_free| at the last accepted state (N), 0 if not computed
  std::vector<double> residual_history, load_factors, mu_history;  // mu: regularisation per factorisation
  std::vector<int> step_iterations;
  bool predictor = false;  // the solve started from the volume-potential solution (SolveOptions::predictor)
  double t_assembly = 0.0, t_factorization = 0.0, t_solve = 0.0, t_total = 0.0;
};

// Products lam^T dR/dtheta of an adjoint vector lam (3n) with the residual sensitivities (the
// transposes of sens_thickness, sens_rest, sens_pressure, sens_cable_EA, sens_cable_rest_length
// applied to lam): thickness (f), rest (3n), pressure, cable_EA (m), cable_rest_length (m).
struct Pullback {
  Eigen::VectorXd thickness, rest, cable_EA, cable_rest_length;
  double pressure = 0.0;
};

class Model {
 public:
  // wrinkling: tension-field (relaxed) membrane law instead of plain SVK (tension_field.hpp).
  // cables: (m, 2) vertex pairs of tension-only cable elements (cable.hpp), part of the sparsity
  // pattern; their EA and rest lengths are in Loads. A model may have cables and no triangles.
  Model(const RowMatX3d& rest, const RowMatX3i& triangles, const std::vector<char>& fixed_dof, double E, double nu,
        bool wrinkling = false, const Eigen::MatrixX2i& cables = Eigen::MatrixX2i(0, 2));
  void set_rest(const RowMatX3d& rest);

  int num_vertices() const { return nv_; }
  int num_faces() const { return nf_; }
  int num_free() const { return nfree_; }
  int num_cables() const { return nc_; }
  bool rim_fixed() const { return rim_fixed_; }
  bool wrinkling() const { return wrinkling_; }

  // All-dof evaluations (x is the flattened (n,3) array).
  double energy(const Eigen::VectorXd& x, const Loads& L) const;
  Eigen::VectorXd residual(const Eigen::VectorXd& x, const Loads& L) const;
  Triplets tangent(const Eigen::VectorXd& x, const Loads& L) const;
  Triplets sens_thickness(const Eigen::VectorXd& x, const Loads& L) const;
  Triplets sens_rest(const Eigen::VectorXd& x, const Loads& L) const;
  Eigen::VectorXd sens_pressure(const Eigen::VectorXd& x, const Loads& L) const;
  Eigen::VectorXd sens_area_load(const Eigen::VectorXd& x) const;
  // lam^T dR/dtheta without the matrices (pullback.cpp); sens_* stay for the matrices themselves.
  Pullback pullback(const Eigen::VectorXd& x, const Loads& L, const Eigen::VectorXd& lam) const;
  Eigen::MatrixXd principal_stress(const Eigen::VectorXd& x) const;  // (f,2) Pa (relaxed when wrinkling)
  // Tension-field state per face by the mixed criterion (tension_field.hpp), whatever the flag:
  // 0 taut, 1 wrinkled, 2 slack; dir (f,3): unit tension direction (current configuration) of
  // the wrinkled faces, zero otherwise.
  void tension_state(const Eigen::VectorXd& x, Eigen::VectorXi& state, RowMatX3d& dir) const;
  // Taut penalty (materialisations that stay taut): Phi = sum_e A_e phi_e / sum_e A_e with A_e the
  // rest areas and phi_e = (max(0, s0 - S2_e) / E)^2, S2_e the minor principal PK2 stress of the
  // plain SVK law (svk_minor_stress, smoothed by delta) whatever the wrinkling flag: the area mean
  // of the squared shortfall of the minor stress below the pretension s0 (Pa), relative to E.
  // Returns Phi and its exact partial derivatives w.r.t. the current positions (gx, 3n) and the rest
  // positions (grest, 3n), by one pass of a 6-seed forward-mode dual per face through its rest and
  // current metrics, chained to the vertices. Phi does not depend on the thickness or the
  // pressure directly (the stress of a face is independent of its thickness; the pressure acts
  // only through x): those partials are zero.
  double taut_penalty(const Eigen::VectorXd& x, double s0, double delta, Eigen::VectorXd& gx,
                      Eigen::VectorXd& grest) const;
  // Cables: d(residual)/d(EA) and d(residual)/d(l0) as triplets (3n x m); axial forces (m) N >= 0;
  // state per cable: 0 taut, 1 in the smoothed transition band, 2 slack (no longer than l0).
  Triplets sens_cable_EA(const Eigen::VectorXd& x, const Loads& L) const;
  Triplets sens_cable_rest_length(const Eigen::VectorXd& x, const Loads& L) const;
  Eigen::VectorXd cable_forces(const Eigen::VectorXd& x, const Loads& L) const;
  Eigen::VectorXi cable_state(const Eigen::VectorXd& x, const Loads& L) const;
  // First-order bound of the round-off error of residual(x) per dof (3n, N) at load factor lam:
  // rounding of the current metric g_ij = e_i.e_j propagated exactly through the element (the
  // CST amplifies it by ~1/h^2 in a sliver of height h, with the cancellations of the nodal
  // forces kept), eps x the element force and load terms, and the stiffness times the spacing of
  // representable positions (the best attainable x). Used by the solver's round-off floor test.
  Eigen::VectorXd residual_floor(const Eigen::VectorXd& x, const Loads& L, double lam) const;

  // Newton with load stepping; x holds the start on entry (fixed dofs at their start positions)
  // and the last accepted state on exit. xfix: target positions of all dofs (used at fixed dofs).
  SolveStats solve(Eigen::VectorXd& x, const Eigen::VectorXd& xfix, const Loads& L, const SolveOptions& o);
  // Solve K^T lam = rhs on free dofs with the tangent of the last converged state (3n in/out).
  Eigen::VectorXd adjoint(const Eigen::VectorXd& rhs);

 private:
  Triplets sens_cable(const Eigen::VectorXd& x, const Loads& L, bool rest_length) const;  // d r / d(EA or l0)
  double element(int e, const double* X, const Loads& L, double lam, double rint[9], double rext[9],
                 Mat9* H, int* state = nullptr) const;
  void gather(int e, const double* X, double x[3][3]) const;
  // Residual (3n) and conservative energy; optionally the free tangent values into kvals_.
  // (tension-field state per face into *states when given)
  double evaluate(const Eigen::VectorXd& x, const Loads& L, double lam, Eigen::VectorXd& r, double& scale,
                  double& eabs, bool matrix, int* nontaut = nullptr, std::vector<signed char>* states = nullptr,
                  Eigen::VectorXd* rint_out = nullptr, Eigen::VectorXd* rext_out = nullptr);
  void assemble_regulariser(const Loads& L);
  bool factorize(double mu, bool symmetric, SolveStats& st);
  // rtol: relative residual the iterative (GMRES) solve of a non-symmetric K may stop at (a Newton
  // step's forcing term); direct solves and rtol <= 1e-12 are exact to rounding
  Eigen::VectorXd solve_free(const Eigen::VectorXd& rhs_free, bool transpose, double rtol = 0.0);
  bool newton(Eigen::VectorXd& x, const Loads& L, double lam, const SolveOptions& o, double& mu, SolveStats& st,
              int& its);
  double free_norm_inf(const Eigen::VectorXd& r) const;
  // one Newton step on the patch around the faces whose state changed (before -> after, patch.cpp); when
  // kept, x moves and the iterate's evaluation (after, rint, rext, Pi, eabs, nontaut; kvals_) is updated
  bool local_correction(Eigen::VectorXd& x, const Loads& L, double lam, double mu,
                        const std::vector<signed char>& before, std::vector<signed char>& after,
                        Eigen::VectorXd& rint, Eigen::VectorXd& rext, double& Pi, double& eabs, int& nontaut);
  std::vector<int> vface_start_, vface_;  // vertex -> faces (CSR), built by local_correction
  // Cable terms: energy returned; internal forces added to r (3n); tangent values added to kv
  // (K_'s free-dof values, at cpos_) and/or to the triplets t (all dofs) when given;
  // |element energy| added to *eabs when given.
  double add_cables(const double* X, const Loads& L, Eigen::VectorXd& r, double* eabs, double* kv,
                    Triplets* t) const;
  void cable_ends(int c, const double* X, double x0[3], double x1[3]) const;
  void init_cables(const Eigen::MatrixX2i& cables);
  void cable_pattern(std::vector<Eigen::Triplet<double>>& trip) const;
  void cable_positions();
  void cable_floor(const double* X, const Loads& L, Eigen::VectorXd& fl) const;
  void cable_regulariser(const Loads& L);
  SolveStats solve_with_predictor(Eigen::VectorXd& x, const Eigen::VectorXd& x_in, const Eigen::VectorXd& xfix,
                                  const Loads& L, const SolveOptions& o, const SolveStats& failed);

  int nv_, nf_, nfree_;
  double E_, nu_, c_;
  bool wrinkling_ = false;  // tension-field (relaxed) law instead of plain SVK
  RowMatX3i tri_;
  RowMatX3d xrest_;
  std::vector<RestMetric<double>> metric_;
  std::vector<int> fid_;  // dof -> free index or -1
  bool rim_fixed_ = true;
  double size_ = 1.0;     // rest bounding-box diagonal
  SpMat K_;               // free-dof pattern (full, both triangles)
  std::vector<int> pos_;  // 81 per element: index into K_ values or -1
  int nc_ = 0;            // cables
  Eigen::MatrixX2i cab_;  // (m, 2) cable vertex pairs
  std::vector<int> cpos_;  // 36 per cable: index into K_ values or -1
  std::vector<double> kvals_, rvals_;
  std::vector<double> ktrial_;  // tangent values at the line search's full-step trial (solver.cpp)
  // Symmetric tangent: Cholesky (analysed once per model). Non-symmetric tangent K: GMRES on K
  // preconditioned by the Cholesky factor of its symmetric part (K + K^T)/2 when that is positive
  // definite (then K is nonsingular), else, or when GMRES does not converge, SparseLU.
  SparseCholesky chol_;
  Eigen::SparseLU<SpMat, Eigen::COLAMDOrdering<int>> lu_;
  std::vector<int> tpos_;     // index in K_'s values of the transposed entry
  std::vector<double> svals_;  // symmetric part of K_ (non-symmetric case)
  bool lu_analyzed_ = false;
  bool nonsym_ = false;   // the last factorisation was of a non-symmetric matrix
  bool precond_ = false;  // ... and chol_ holds its symmetric part (GMRES); else lu_ holds K_
  bool lu_factor();       // SparseLU of the current K_ values
  Eigen::VectorXd gmres(const Eigen::VectorXd& b, bool transpose, bool& converged, double rtol = 0.0) const;
  // last converged state, for adjoint solves
  bool have_state_ = false, state_factored_ = false;
  bool tangent_at_state_ = false;  // kvals_ holds the tangent at the converged state (solver.cpp)
  int nontaut_state_ = 0;          // wrinkled or slack faces at the converged state
  void converged_tangent(int nontaut);
  bool factored_in_solve_ = false;  // chol_ / lu_ hold a valid factor of the current solve's Newton steps
  double refine(const Eigen::VectorXd& b, Eigen::VectorXd& y, int maxit, bool strict);
  double adjoint_mu_ = 0.0;      // regularisation of the adjoint's factor (refined against kstate_)
  std::vector<double> kstate_;   // exact free tangent values at the converged state (adjoint)
  Eigen::VectorXd xstate_;
  Loads lstate_;
};

}  // namespace pneuform
