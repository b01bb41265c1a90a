// Newton-Raphson on the total potential with an exact tangent, Armijo line search, sparse
// supernodal Cholesky (cholesky.hpp; symbolic analysis once per model), automatic load stepping
// and a regularised start.
//
// Regularisation: the tangent is factorised as K + mu E R, where R is the geometric stiffness of
// a unit isotropic prestress (a Laplacian on the rest mesh, positive definite once fixed dofs
// are removed), i.e. the tangent of the membrane with an added prestress mu E. mu starts at 0
// (plain Newton). When the factor is not positive definite (the flat, stress-free start has zero
// out-of-plane stiffness; compression), the step is longer than the model, or the line search
// fails, mu becomes max(10 mu, 1e-4); after a full step it shrinks tenfold and drops to 0 below
// 1e-9, so the last iterations are (nearly) pure Newton and converge quadratically. A step longer
// than the model by a factor f >= 10 at mu >= 1e-4 (where the regulariser carries the soft modes,
// so |d| ~ 1/mu) skips the decades that would still be too long: mu x 10^ceil(log10 f) (at most
// 1e3), the mu the tenfold steps would reach without their wasted factorisations.
// Tension field (wrinkling): a wrinkled face has no stiffness against its lateral strain and a
// slack face none at all, so the exact tangent is singular wherever the wrinkles are free to
// form (the relaxed energy is flat along them). While any face is wrinkled or slack mu is kept at
// least kMuWrinkle = 1e-8 (a prestress of 1e-8 E in the factorised matrix only: the residual and
// the energy stay exact, so the converged state is exact; Newton's contraction is then of the
// order of 1e-8 E / (stiffness), quadratic in practice down to the tolerance).
// Chord steps: after a full Newton step from x0 to x1 that changed no face's tension-field state,
// the factor of x0's tangent is used once more, with the residual at x1 (one back-substitution,
// no factorisation); the step is kept if it passes the line search's Armijo test at step 1, else
// x1 stands. Near the solution this makes each iteration two steps of one factor (Newton then a
// chord step: convergence of order 3 in exact arithmetic for smooth problems), e.g. 9 instead of
// 11 factorisations for the taut 10k-triangle square of bench_membrane.py. A face that changed
// state makes x0's tangent a model of another branch of the relaxed law (the wrinkled branch has
// no lateral stiffness), whose chord steps increase the potential: then none is tried.
// Local correction of the tension-field front (patch.cpp): after a full Newton step that changed
// the state of some faces (wrinkling), one Newton step on a small patch around them, the rest
// held; kept if it decreases the potential, and then the iterate's residual, potential, states and
// tangent are updated on that patch (no new global evaluation). The wrinkling square of
// bench_membrane.py: 14 -> 11 Newton iterations, 16 -> 13 factorisations, the same converged state
// (to 1e-14 m). Near the solution no face changes state: pure Newton.
// The line search's first trial (the full step) assembles the tangent too; when it is accepted,
// the next iteration starts from those values instead of evaluating the same state again.
// Non-conservative loads (follower pressure on a free rim, area load per current area) make the
// tangent non-symmetric: then it is solved by GMRES preconditioned with the Cholesky factor of its
// symmetric part (or SparseLU when that part is not positive definite or GMRES stalls) and the
// line search runs on |r|.
//
// Adjoint: Newton stops at an iterate whose tangent it assembled, so K^T lam = rhs is solved with
// that tangent (no second assembly). The factor of Newton's last step (a nearby state with the same
// regularisation) preconditions an iterative refinement against it; only when a sweep does not
// contract tenfold or the last correction stays above 1e-12 |lam| is the tangent at the state
// factorised (K + kMuWrinkle E R with wrinkled faces, refined against the exact K).
//
// Convergence: max|r_free| <= tol * max(max|f_int|, max|f_ext|) ("tolerance"). In badly conditioned
// meshes (a sliver of height h amplifies the rounding of the current metric by ~1/h^2) that can
// lie below what double precision can resolve: Newton then stalls, its steps driven by the
// round-off noise of the residual. So, once the residual stops decreasing (it fell by less than
// 10x over the last iteration) and the Newton step is negligible (<= sqrt(eps) x the model size),
// the round-off floor of the residual is estimated (Model::residual_floor, a first-order bound of
// the rounding error of r at x) and the state is accepted as "round-off floor" when
// |r_i| <= floor_i at every free dof (the floor is already a worst-case bound: no factor on top),
// provided the floor itself is below 1e-3 x the force scale (else the mesh is too ill-conditioned
// for double precision and the solve is reported as not converged). A residual above the floor is
// never accepted this way.
#include <chrono>
#include <cmath>
#include <limits>

#include "model.hpp"

namespace pneuform {

namespace {
constexpr double kFloorFactor = 1.0;  // the floor is already a worst-case bound
constexpr double kFloorMax = 1e-3;    // a floor above 1e-3 x the force scale: the residual is unresolvable
constexpr double kMuWrinkle = 1e-8;   // least regularisation while a face is wrinkled or slack
// the last refinement correction / |y| accepted with the solver's factor: each kept sweep contracted
// tenfold, so the error left after it is at most 1e-13 |y|
constexpr double kAdjointStale = 1e-12;
double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

void Model::assemble_regulariser(const Loads& L) {
  std::fill(rvals_.begin(), rvals_.end(), 0.0);
  for (int e = 0; e < nf_; ++e) {
    const RestMetric<double>& m = metric_[e];
    const double w = L.thickness[e] * m.A0;
    double B[3][3];
    regulariser_block(m, B);
    const int* p = &pos_[size_t(e) * 81];
    for (int A = 0; A < 3; ++A)
      for (int Bn = 0; Bn < 3; ++Bn)
        for (int k = 0; k < 3; ++k) {
          int q = p[(3 * A + k) * 9 + 3 * Bn + k];
          if (q >= 0) rvals_[q] += w * B[A][Bn];
        }
  }
  cable_regulariser(L);
}

bool Model::factorize(double mu, bool symmetric, SolveStats& st) {
  double t0 = now();
  double* v = K_.valuePtr();
  const double s = mu * E_;
  for (size_t i = 0; i < kvals_.size(); ++i) v[i] = kvals_[i] + s * rvals_[i];
  bool ok;
  if (!chol_.analyzed()) chol_.analyze(K_);
  nonsym_ = !symmetric;
  precond_ = false;
  if (symmetric) {
    ok = nfree_ > 0 && chol_.factorize(K_.valuePtr());
  } else {
    svals_.resize(kvals_.size());
    for (size_t i = 0; i < svals_.size(); ++i) svals_[i] = 0.5 * (v[i] + v[tpos_[i]]);
    precond_ = nfree_ > 0 && chol_.factorize(svals_.data());
    ok = precond_ || lu_factor();
  }
  st.factor_nnz = long(chol_.nnz_factor());
  factored_in_solve_ = ok;  // the last factorisation of this solve succeeded
  ++st.factorizations;
  st.mu_history.push_back(ok ? mu : -mu - 1.0);
  st.t_factorization += now() - t0;
  return ok;
}

bool Model::lu_factor() {
  if (!lu_analyzed_) {
    lu_.analyzePattern(K_);
    lu_analyzed_ = true;
  }
  lu_.factorize(K_);
  return lu_.info() == Eigen::Success;
}

// Restarted GMRES(30) on K x = b (or K^T x = b), right-preconditioned by the Cholesky factor M of
// the symmetric part S of K. With S positive definite, M^-1 K = I + S^-1 A (A the antisymmetric
// part) has its eigenvalues on the line 1 + i t, |t| <= ||S^-1/2 A S^-1/2||: small for load
// stiffnesses that are a perturbation of the membrane's, so a few iterations suffice.
// Converged: ||b - K x|| <= max(rtol ||b||, 1e-12 ||b||, 1e-15 ||K||_1 ||x||) (the last: a backward
// error a direct solver would give; the attainable residual grows with the conditioning of K; rtol:
// a Newton step's forcing term). Not converged after 120 iterations or when a restart cycle does
// not halve the residual.
Eigen::VectorXd Model::gmres(const Eigen::VectorXd& b, bool transpose, bool& converged, double rtol) const {
  const int n = nfree_, m = 30, maxit = 120;
  double knorm = 0.0;
  for (int j = 0; j < nfree_; ++j) knorm = std::max(knorm, K_.col(j).cwiseAbs().sum());
  const double rel = std::max(rtol, 1e-12);
  double tol = rel * b.norm();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n), r = b, w(n), z(n);
  Eigen::MatrixXd V(n, m + 1), H = Eigen::MatrixXd::Zero(m + 1, m);
  Eigen::VectorXd g(m + 1), cs(m), sn(m);
  auto apply = [&](const Eigen::VectorXd& v, Eigen::VectorXd& out) {
    if (transpose)
      out.noalias() = K_.transpose() * v;
    else
      out.noalias() = K_ * v;
  };
  converged = false;
  int total = 0;
  double beta = r.norm(), previous = std::numeric_limits<double>::infinity();
  while (beta > tol && beta <= 0.5 * previous && total < maxit) {
    previous = beta;
    V.col(0) = r / beta;
    g.setZero();
    g[0] = beta;
    int j = 0;
    while (j < m && total < maxit) {
      z = chol_.solve(V.col(j));
      apply(z, w);
      for (int pass = 0; pass < 2; ++pass)  // modified Gram-Schmidt, twice
        for (int i = 0; i <= j; ++i) {
          const double h = w.dot(V.col(i));
          H(i, j) += h;
          w -= h * V.col(i);
        }
      H(j + 1, j) = w.norm();
      if (H(j + 1, j) > 0.0) V.col(j + 1) = w / H(j + 1, j);
      for (int i = 0; i < j; ++i) {
        const double t = cs[i] * H(i, j) + sn[i] * H(i + 1, j);
        H(i + 1, j) = -sn[i] * H(i, j) + cs[i] * H(i + 1, j);
        H(i, j) = t;
      }
      const double den = std::hypot(H(j, j), H(j + 1, j));
      cs[j] = H(j, j) / den;
      sn[j] = H(j + 1, j) / den;
      H(j, j) = den;
      H(j + 1, j) = 0.0;
      g[j + 1] = -sn[j] * g[j];
      g[j] *= cs[j];
      ++j;
      ++total;
      if (std::abs(g[j]) <= tol || !(den > 0.0)) break;
    }
    const Eigen::VectorXd y = H.topLeftCorner(j, j).triangularView<Eigen::Upper>().solve(g.head(j));
    x += chol_.solve(V.leftCols(j) * y);
    H.setZero();
    apply(x, w);
    r = b - w;
    beta = r.norm();
    tol = std::max(rel * b.norm(), 1e-15 * knorm * x.norm());
    if (!std::isfinite(beta)) break;
  }
  converged = beta <= tol && x.allFinite();
  return x;
}

Eigen::VectorXd Model::solve_free(const Eigen::VectorXd& b, bool transpose, double rtol) {
  if (!nonsym_) return chol_.solve(b);
  if (precond_) {
    bool converged;
    Eigen::VectorXd x = gmres(b, transpose, converged, rtol);
    if (converged) return x;
    precond_ = false;  // from now on this K_ is solved by LU
    if (!lu_factor()) return Eigen::VectorXd::Constant(b.size(), std::numeric_limits<double>::quiet_NaN());
  }
  if (transpose) return lu_.transpose().solve(b);
  return lu_.solve(b);
}

bool Model::newton(Eigen::VectorXd& x, const Loads& L, double lam, const SolveOptions& o, double& mu,
                   SolveStats& st, int& its) {
  const bool sym = L.conservative();
  Eigen::VectorXd r, rt, rf(nfree_), d(nfree_), xt;
  Eigen::VectorXd ri, re, rit, ret;  // internal and external parts of r and rt
  double scale, eabs, st_scale, st_eabs;
  double rn_prev = std::numeric_limits<double>::infinity();
  const double step_negligible = std::sqrt(std::numeric_limits<double>::epsilon());
  // The line search's first trial (the full step, which is usually accepted) also assembles the
  // tangent there, into ktrial_: once accepted it is the next iterate's, whose evaluation is then
  // not repeated (the same x, the same numbers).
  bool evaluated = false;
  int nontaut = 0, nontaut_t = 0;
  std::vector<signed char> sx, sxt;  // tension-field state per face at x and at the trial
  double Pi = 0.0, Pt = 0.0;
  ktrial_.resize(kvals_.size());
  // Armijo test of a trial (rt, Pt) at step alpha along a direction of slope r.d from a state of
  // potential P0, |element energy| eabs0 and free residual norm rn0 (2-norm): the potential when
  // symmetric, else |r| (or the trial converged)
  auto armijo = [&](double Pt, double P0, double eabs0, double slope, double rn0, double alpha) {
    const double rtn_inf = free_norm_inf(rt);
    if (!std::isfinite(Pt) || !std::isfinite(rtn_inf)) return false;
    if (sym) return Pt <= P0 + 1e-4 * alpha * slope + 1e-12 * eabs0;
    double rt2 = 0.0;
    for (int i = 0; i < 3 * nv_; ++i)
      if (fid_[i] >= 0) rt2 += rt[i] * rt[i];
    return std::sqrt(rt2) <= (1.0 - 1e-4 * alpha) * rn0 || rtn_inf <= o.tol * st_scale;
  };
  // the fully evaluated trial (states, tangent, residual, potential) becomes the iterate's
  auto adopt_trial = [&]() {
    sx.swap(sxt);
    kvals_.swap(ktrial_);
    r.swap(rt);
    ri.swap(rit);
    re.swap(ret);
    Pi = Pt;
    scale = st_scale;
    eabs = st_eabs;
    nontaut = nontaut_t;
  };
  its = 0;
  for (;;) {
    double t0 = now();
    if (!evaluated) Pi = evaluate(x, L, lam, r, scale, eabs, true, &nontaut, &sx, &ri, &re);
    evaluated = false;
    st.t_assembly += now() - t0;
    if (wrinkling_ && nontaut > 0) mu = std::max(mu, kMuWrinkle);
    const double rn = free_norm_inf(r);
    st.residual_history.push_back(rn);
    st.residual = rn;
    if (!std::isfinite(rn)) return false;
    if (rn <= o.tol * scale) {
      st.criterion = "tolerance";
      st.residual_floor = 0.0;
      converged_tangent(nontaut);
      return true;
    }
    if (its >= o.maxiter) return false;
    bool stagnant = its > 0 && rn > 0.1 * rn_prev;  // no longer converging quadratically
    // inexact Newton (Eisenstat & Walker): an iterative solve of the step stops at a relative
    // residual that shrinks with the residual (<= 1e-2, rn / scale near the solution), so the
    // convergence stays quadratic while the far iterates do not pay for 12 digits
    const double forcing = std::min(1e-2, rn / std::max(scale, 1e-300));
    rn_prev = rn;
    for (int i = 0; i < 3 * nv_; ++i)
      if (fid_[i] >= 0) rf[fid_[i]] = r[i];
    const double rn2 = rf.norm();
    const double cap = std::max(size_, (x.reshaped(3, nv_).rowwise().maxCoeff() - x.reshaped(3, nv_).rowwise().minCoeff()).norm());
    bool accepted = false, same_states = false;
    double grow = 10.0;  // the next mu increase
    for (int attempt = 0; attempt < 40 && !accepted; ++attempt) {
      if (attempt > 0) mu = std::max(grow * mu, 1e-4);
      grow = 10.0;
      if (mu > 1e8) return false;
      if (!factorize(mu, sym, st)) continue;
      double t1 = now();
      d = -solve_free(rf, false, forcing);
      st.t_solve += now() - t1;
      if (!d.allFinite()) continue;
      const double dmax = d.lpNorm<Eigen::Infinity>();
      if (dmax > cap) {
        if (mu >= 1e-4) grow = std::pow(10.0, std::min(3.0, std::max(1.0, std::ceil(std::log10(dmax / cap)))));
        continue;
      }
      if (stagnant && dmax <= step_negligible * cap) {
        stagnant = false;  // estimate the floor once per iteration
        if (mu > 0.0 && !(wrinkling_ && nontaut > 0) && factorize(0.0, sym, st)) {  // near the solution: pure Newton
          double t3 = now();
          Eigen::VectorXd d0 = -solve_free(rf, false);
          st.t_solve += now() - t3;
          if (d0.allFinite() && d0.lpNorm<Eigen::Infinity>() <= step_negligible * cap && (!sym || rf.dot(d0) < 0.0)) {
            d.swap(d0);
            mu = 0.0;
          }
        }
        const Eigen::VectorXd fl = residual_floor(x, L, lam);
        bool below = true;  // every free dof within its own floor
        for (int i = 0; i < 3 * nv_ && below; ++i)
          if (fid_[i] >= 0) below = std::abs(r[i]) <= kFloorFactor * fl[i];
        const double floor = free_norm_inf(fl);
        if (below) {
          st.residual_floor = floor;
          // at the floor, but the floor is too coarse. With wrinkling the forces themselves can
          // vanish (a slack membrane, faces at the wrinkled | slack boundary): the force scale is
          // then at least that of a strain sqrt(eps) (the solver's negligible step) over the model
          const double fscale = wrinkling_ ? std::max(scale, E_ * L.thickness.maxCoeff() * size_ * step_negligible) : scale;
          if (floor > kFloorMax * fscale) return false;
          st.criterion = "round-off floor";
          converged_tangent(nontaut);
          return true;
        }
        // A negligible step cannot be judged by a line search (the potential and the residual
        // are both at their noise level): take it in full, to polish the well-resolved dofs.
        for (int i = 0; i < 3 * nv_; ++i)
          if (fid_[i] >= 0) x[i] += d[fid_[i]];
        accepted = true;
        break;
      }
      const double slope = rf.dot(d);
      if (sym && !(slope < 0.0)) continue;
      double alpha = 1.0;
      for (int ls = 0; ls < 30; ++ls) {
        xt = x;
        for (int i = 0; i < 3 * nv_; ++i)
          if (fid_[i] >= 0) xt[i] += alpha * d[fid_[i]];
        double t2 = now();
        if (alpha == 1.0) {
          kvals_.swap(ktrial_);  // kvals_ (this iterate's tangent) stays intact for a retry at another mu
          Pt = evaluate(xt, L, lam, rt, st_scale, st_eabs, true, &nontaut_t, &sxt, &rit, &ret);
          kvals_.swap(ktrial_);
        } else {
          Pt = evaluate(xt, L, lam, rt, st_scale, st_eabs, false);
        }
        st.t_assembly += now() - t2;
        if (armijo(Pt, Pi, eabs, slope, rn2, alpha)) {
          accepted = true;
          break;
        }
        if (sym) {  // safeguarded quadratic interpolation
          double den = 2.0 * (Pt - Pi - slope * alpha);
          double an = den > 0 ? -slope * alpha * alpha / den : 0.5 * alpha;
          alpha = std::isfinite(an) ? std::min(0.5 * alpha, std::max(0.1 * alpha, an)) : 0.5 * alpha;
        } else {
          alpha *= 0.5;
        }
      }
      if (accepted) {
        x.swap(xt);
        if (alpha == 1.0) {
          evaluated = true;  // the next iterate's residual, energy and tangent: those of the trial
          same_states = sx == sxt;
          adopt_trial();
          mu *= 0.1;
          if (mu < 1e-9) mu = 0.0;
        }
      }
    }
    if (!accepted) return false;
    if (evaluated && !same_states && wrinkling_ && o.local && !(free_norm_inf(r) <= o.tol * scale) &&
        local_correction(x, L, lam, std::max(mu, kMuWrinkle), sxt, sx, ri, re, Pi, eabs, nontaut)) {
      // x moved on the patch; its residual, potential, states and tangent were updated there
      r = ri + re;
      scale = std::max(ri.lpNorm<Eigen::Infinity>(), re.lpNorm<Eigen::Infinity>());
      ++st.local_steps;
    } else if (evaluated && same_states && o.chord && !(free_norm_inf(r) <= o.tol * scale)) {
      // chord step: the factor of this iteration solved again with the residual at the new
      // iterate (one back-substitution, no factorisation), kept if its full step decreases the
      // potential (|r| when non-symmetric) by the same Armijo test as a Newton step
      for (int i = 0; i < 3 * nv_; ++i)
        if (fid_[i] >= 0) rf[fid_[i]] = r[i];
      double t1 = now();
      Eigen::VectorXd dc = -solve_free(rf, false, forcing);
      st.t_solve += now() - t1;
      const double slope = rf.dot(dc);
      if (dc.allFinite() && dc.lpNorm<Eigen::Infinity>() <= cap && (!sym || slope < 0.0)) {
        xt = x;
        for (int i = 0; i < 3 * nv_; ++i)
          if (fid_[i] >= 0) xt[i] += dc[fid_[i]];
        double t2 = now();
        kvals_.swap(ktrial_);
        Pt = evaluate(xt, L, lam, rt, st_scale, st_eabs, true, &nontaut_t, &sxt, &rit, &ret);
        kvals_.swap(ktrial_);
        st.t_assembly += now() - t2;
        if (armijo(Pt, Pi, eabs, slope, rf.norm(), 1.0)) {
          x.swap(xt);
          adopt_trial();
          ++st.chord_steps;
        }
      }
    }
    ++its;
    ++st.iterations;
  }
}

SolveStats Model::solve(Eigen::VectorXd& x, const Eigen::VectorXd& xfix, const Loads& L, const SolveOptions& o) {
  double t0 = now();
  SolveStats st;
  have_state_ = state_factored_ = tangent_at_state_ = factored_in_solve_ = false;
  assemble_regulariser(L);
  Eigen::VectorXd xs = x;  // start positions of the fixed dofs
  const Eigen::VectorXd x_in = x;
  double lam = 0.0, dlam = 1.0, mu = 0.0;
  while (lam < 1.0) {
    double trial = std::min(1.0, lam + dlam);
    Eigen::VectorXd xt = x;
    for (int i = 0; i < 3 * nv_; ++i)
      if (fid_[i] < 0) xt[i] = xs[i] + trial * (xfix[i] - xs[i]);
    int its = 0;
    double mu_try = mu;
    bool ok = newton(xt, L, trial, o, mu_try, st, its);
    st.step_iterations.push_back(ok ? its : -its);
    if (ok) {
      x = xt;
      lam = trial;
      mu = mu_try;
      ++st.load_steps;
      st.load_factors.push_back(lam);
      if (its <= 8) dlam *= 2.0;
    } else {
      if (!o.load_stepping) break;
      dlam = 0.5 * (trial - lam);
      if (dlam < o.min_step) break;
    }
  }
  st.load_factor = lam;
  st.converged = lam >= 1.0;
  if (st.converged) {
    have_state_ = true;
    xstate_ = x;
    lstate_ = L;
  }
  st.t_total = now() - t0;
  if (!st.converged && o.predictor && o.load_stepping && L.follower && L.pressure != 0.0)
    return solve_with_predictor(x, x_in, xfix, L, o, st);
  return st;
}

// Follower pressure on a free rim is non-conservative: the line search then runs on |r|, which a
// regularised step from a flat, stress-free start need not decrease to first order, and stiff
// members (edge cables, EA/l0 >> E t) make |r| grow at second order. When that fails, the same
// pressure as the volume potential -p V (symmetric, with an energy line search) is solved first
// and the follower problem is restarted from its equilibrium (they differ only at the free rim).
SolveStats Model::solve_with_predictor(Eigen::VectorXd& x, const Eigen::VectorXd& x_in, const Eigen::VectorXd& xfix,
                                       const Loads& L, const SolveOptions& o, const SolveStats& failed) {
  Loads Lv = L;
  Lv.follower = false;
  SolveOptions op = o;
  op.predictor = false;
  Eigen::VectorXd xv = x_in;
  SolveStats sv = solve(xv, xfix, Lv, op);
  if (!sv.converged) {
    have_state_ = state_factored_ = false;
    return failed;
  }
  SolveStats sc = solve(xv, xfix, L, op);
  sc.predictor = true;
  sc.iterations += failed.iterations + sv.iterations;
  sc.factorizations += failed.factorizations + sv.factorizations;
  sc.chord_steps += failed.chord_steps + sv.chord_steps;
  sc.local_steps += failed.local_steps + sv.local_steps;
  sc.t_assembly += failed.t_assembly + sv.t_assembly;
  sc.t_factorization += failed.t_factorization + sv.t_factorization;
  sc.t_solve += failed.t_solve + sv.t_solve;
  sc.t_total += failed.t_total + sv.t_total;
  if (!sc.converged) return failed;
  x = xv;
  return sc;
}

// Newton stops at an iterate whose tangent it has assembled (fresh, adopted from the line search's
// full-step trial, or updated on the patch of a local correction): kvals_ then holds the tangent
// at the converged state, and the adjoint factorises it without assembling it again.
void Model::converged_tangent(int nontaut) {
  tangent_at_state_ = true;
  nontaut_state_ = nontaut;
}

// Iterative refinement of y against the exact tangent at the converged state (kstate_):
// y += M^-T (b - K^T y), M the factor in chol_ / lu_. Stops when the correction reaches round-off,
// stops halving (K singular along a free wrinkle: the regularised solution is kept), after maxit
// sweeps, or (strict) when a sweep does not shrink the correction tenfold. Returns the last
// correction relative to |y| (infinity when none was kept).
double Model::refine(const Eigen::VectorXd& b, Eigen::VectorXd& y, int maxit, bool strict) {
  const int* outer = K_.outerIndexPtr();
  const int* inner = K_.innerIndexPtr();
  double last = std::numeric_limits<double>::infinity();
  for (int it = 0; it < maxit; ++it) {
    Eigen::VectorXd res = b;
    for (int j = 0; j < nfree_; ++j) {
      double s = 0.0;
      for (int q = outer[j]; q < outer[j + 1]; ++q) s += kstate_[q] * y[inner[q]];
      res[j] -= s;
    }
    Eigen::VectorXd dy = solve_free(res, true);
    const double n = dy.lpNorm<Eigen::Infinity>();
    if (!(n < (strict ? 0.1 : 0.5) * last)) break;
    y += dy;
    last = n;
    if (n <= 1e-15 * y.lpNorm<Eigen::Infinity>()) break;
  }
  return last / y.lpNorm<Eigen::Infinity>();
}

Eigen::VectorXd Model::adjoint(const Eigen::VectorXd& rhs) {
  if (!have_state_) throw std::runtime_error("adjoint: no converged state; call solve() first");
  Eigen::VectorXd b(nfree_);
  for (int i = 0; i < 3 * nv_; ++i)
    if (fid_[i] >= 0) b[fid_[i]] = rhs[i];
  Eigen::VectorXd y;
  bool done = false;
  if (!state_factored_ && tangent_at_state_ && factored_in_solve_ && !nonsym_ && lstate_.conservative()) {
    // The factor of the solver's last Newton step (a nearby state, the same regularisation) as the
    // preconditioner of the refinement against the exact tangent at the converged state: no new
    // factorisation when the refinement reaches round-off within a few sweeps, each of them a
    // tenfold contraction; otherwise the tangent at the state is factorised below.
    kstate_ = kvals_;
    y = solve_free(b, true);
    done = y.allFinite() && refine(b, y, 8, true) <= kAdjointStale;
  } else if (!state_factored_ && tangent_at_state_ && factored_in_solve_ && nonsym_ && precond_) {
    // Non-symmetric tangent: GMRES on the exact tangent at the converged state, preconditioned by
    // the Cholesky factor of the symmetric part from the solver's last Newton step (a nearby state,
    // with the regularisation of the wrinkled faces): no factorisation and no refinement. Where the
    // exact tangent is singular (free wrinkles) GMRES does not converge, and the regularised
    // adjoint below is used.
    kstate_ = kvals_;
    std::copy(kvals_.begin(), kvals_.end(), K_.valuePtr());
    bool converged = false;
    y = gmres(b, true, converged);
    done = converged && y.allFinite();
  }
  if (!done) {
    if (!state_factored_) {
      int nontaut = nontaut_state_;
      if (!tangent_at_state_) {  // kvals_ no longer holds the tangent the solver converged with
        Eigen::VectorXd r;
        double scale, eabs;
        evaluate(xstate_, lstate_, 1.0, r, scale, eabs, true, &nontaut);
      }
      SolveStats st;
      // with wrinkled or slack faces the exact tangent may be singular along the free wrinkles: the
      // adjoint is factorised with the regularised tangent the solver converged with
      // (K + kMuWrinkle E R) and the solution refined against the exact K^T below
      const double mu = nontaut > 0 ? kMuWrinkle : 0.0;
      adjoint_mu_ = mu;
      kstate_ = kvals_;
      if (!factorize(mu, lstate_.conservative(), st)) {
        // symmetric but not positive definite (a converged state may be unstable): LU still
        // solves a nonsingular system
        if (!lstate_.conservative() || !factorize(mu, false, st))
          throw std::runtime_error("adjoint: the tangent at the converged state is singular");
      }
      state_factored_ = true;
    }
    y = solve_free(b, true);
    // iterative refinement, so that the adjoint (and the gradients) are those of the exact tangent;
    // the contraction is of the order of kMuWrinkle E / stiffness
    if (adjoint_mu_ > 0.0) refine(b, y, 30, false);
  }
  Eigen::VectorXd out = Eigen::VectorXd::Zero(3 * nv_);
  for (int i = 0; i < 3 * nv_; ++i)
    if (fid_[i] >= 0) out[i] = y[fid_[i]];
  return out;
}

}  // namespace pneuform
