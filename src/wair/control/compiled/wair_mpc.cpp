/* wair_mpc.cpp: the one translation unit that includes ProxSuite (its dense solver compiles in
 * about 20 s; keep it the only one). The C API is wair_mpc.h; what each step does, and why, is
 * the Python reference's (wair.control.mpc, wair.control.qp), mirrored operation for operation so
 * that the two agree to rounding:
 *
 *   PolicyQp     wair.control.qp.ProxQp: ProxSuite's dense QP with the warm -> cold policy;
 *   Certificate  wair.control.qp._Certificate: the duality gap of ProxSuite's multipliers;
 *   wair_mpc     wair.control.mpc.Mpc (engine "python"): checks, re-linearisation, g = M w, the
 *                solve (PolicyQp, or DAQP's wair_daqp of wair_daqp.cpp with qp_solver WAIR_QP_DAQP),
 *                admissibility of u_0 (ForceLimits.admissible), fallback and projection
 *                (Mpc._fallback, ForceLimits.project).
 */
#include "wair_mpc.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

// Eigen's products warn of maybe-uninitialized values at -O3 (a false positive in its headers).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <proxsuite/proxqp/dense/dense.hpp>
#pragma GCC diagnostic pop

namespace {

namespace pq = proxsuite::proxqp;
using proxsuite::nullopt;
using isize = proxsuite::linalg::veg::isize;
using Vec = Eigen::VectorXd;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatRef = pq::dense::MatRef<double>;  // row-major, as the C API's matrices
using VecRef = pq::dense::VecRef<double>;
using OptMat = proxsuite::optional<MatRef>;
using OptVec = proxsuite::optional<VecRef>;
using SettingList = std::vector<std::pair<std::string, double>>;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kHuge = 1e300;        // QP data beyond it would overflow float64: WAIR_OVERFLOW
constexpr double kBoundInfinity = 1e19;  // ProxSuite's: bounds beyond it are absent
constexpr double kGapTol = 1e-6;       // the certificate's duality gap, cost units (_Certificate.gap_tol)
constexpr double kDriftTie = 1e-9;     // N: a drift of lambda_y within it of relinearise_dlambda is none

// ------------------------------------------------------------------------------- settings
// ProxSuite's settings by the names of its Python binding (all but initial_guess, the policy's).
enum class Kind { Real, Int, Bool, Enum2, Enum3 };

template <class F>
bool assign(F &field, Kind kind, double v) {
    if (std::isnan(v)) return false;
    if (kind == Kind::Real) {
        field = static_cast<F>(v);
        return true;
    }
    if (v != std::floor(v) || std::fabs(v) > 1e15) return false;
    if ((kind == Kind::Enum2 && (v < 0 || v > 1)) || (kind == Kind::Enum3 && (v < 0 || v > 2))) return false;
    if (kind == Kind::Bool) v = v != 0.0;
    field = static_cast<F>(static_cast<long long>(v));
    return true;
}

bool apply_setting(pq::Settings<double> &s, const std::string &name, double v) {
#define WAIR_SETTING(field, kind) \
    if (name == #field) return assign(s.field, Kind::kind, v);
    WAIR_SETTING(default_rho, Real)
    WAIR_SETTING(default_mu_eq, Real)
    WAIR_SETTING(default_mu_in, Real)
    WAIR_SETTING(alpha_bcl, Real)
    WAIR_SETTING(beta_bcl, Real)
    WAIR_SETTING(refactor_dual_feasibility_threshold, Real)
    WAIR_SETTING(refactor_rho_threshold, Real)
    WAIR_SETTING(mu_min_eq, Real)
    WAIR_SETTING(mu_min_in, Real)
    WAIR_SETTING(mu_max_eq_inv, Real)
    WAIR_SETTING(mu_max_in_inv, Real)
    WAIR_SETTING(mu_update_factor, Real)
    WAIR_SETTING(cold_reset_mu_eq, Real)
    WAIR_SETTING(cold_reset_mu_in, Real)
    WAIR_SETTING(eps_abs, Real)
    WAIR_SETTING(eps_rel, Real)
    WAIR_SETTING(eps_duality_gap_abs, Real)
    WAIR_SETTING(eps_duality_gap_rel, Real)
    WAIR_SETTING(preconditioner_accuracy, Real)
    WAIR_SETTING(eps_primal_inf, Real)
    WAIR_SETTING(eps_dual_inf, Real)
    WAIR_SETTING(alpha_gpdal, Real)
    WAIR_SETTING(default_H_eigenvalue_estimate, Real)
    WAIR_SETTING(max_iter, Int)
    WAIR_SETTING(max_iter_in, Int)
    WAIR_SETTING(nb_iterative_refinement, Int)
    WAIR_SETTING(preconditioner_max_iter, Int)
    WAIR_SETTING(frequence_infeasibility_check, Int)
    WAIR_SETTING(verbose, Bool)
    WAIR_SETTING(update_preconditioner, Bool)
    WAIR_SETTING(compute_preconditioner, Bool)
    WAIR_SETTING(compute_timings, Bool)
    WAIR_SETTING(check_duality_gap, Bool)
    WAIR_SETTING(bcl_update, Bool)
    WAIR_SETTING(primal_infeasibility_solving, Bool)
    WAIR_SETTING(merit_function_type, Enum2)
    WAIR_SETTING(sparse_backend, Enum3)
#undef WAIR_SETTING
    return false;
}

int status_of(pq::QPSolverOutput s) {
    switch (s) {
        case pq::QPSolverOutput::PROXQP_SOLVED: return WAIR_SOLVED;
        case pq::QPSolverOutput::PROXQP_MAX_ITER_REACHED: return WAIR_MAX_ITER;
        case pq::QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE: return WAIR_PRIMAL_INFEASIBLE;
        case pq::QPSolverOutput::PROXQP_DUAL_INFEASIBLE: return WAIR_DUAL_INFEASIBLE;
        case pq::QPSolverOutput::PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: return WAIR_CLOSEST_PRIMAL_FEASIBLE;
        case pq::QPSolverOutput::PROXQP_NOT_RUN: return WAIR_NOT_RUN;
    }
    return WAIR_UNKNOWN;
}

bool all_finite(const double *x, isize n) {
    for (isize i = 0; i < n; i++)
        if (!std::isfinite(x[i])) return false;
    return true;
}

// ------------------------------------------------------------------------------- certificate
// wair.control.qp._Certificate: with stationarity, x is optimal iff every row i of value v_i in
// [l_i, u_i] has max(z_i, 0) (u_i - v_i) + min(z_i, 0) (l_i - v_i) = 0; the gap is
// z . (a - v) + |z| . r (a, r the centre and half-width of two-sided rows; on one-sided rows a is
// the finite bound, r = 0 and z must have the sign that bound allows; on free rows z = 0).
class Certificate {
  public:
    // Rows [C; I] (the identity with box bounds) with bounds [l; l_box], [u; u_box].
    void set(const RowMat &c, const Vec &l, const Vec &u, const Vec *l_box, const Vec *u_box, double tol) {
        c_ = c;
        n_c_ = c.rows();
        isize n = c.cols(), rows = n_c_ + (l_box ? n : 0);
        lo_.resize(rows);
        hi_.resize(rows);
        lo_.head(n_c_) = l;
        hi_.head(n_c_) = u;
        if (l_box) {
            lo_.tail(n) = *l_box;
            hi_.tail(n) = *u_box;
        }
        a_.resize(rows);
        half_.resize(rows);
        v_.resize(rows);
        pos_.clear();
        neg_.clear();
        free_.clear();
        for (isize i = 0; i < rows; i++) {
            bool lo_ok = std::isfinite(lo_[i]) && lo_[i] > -kBoundInfinity;
            bool hi_ok = std::isfinite(hi_[i]) && hi_[i] < kBoundInfinity;
            bool both = lo_ok && hi_ok;
            a_[i] = both ? 0.5 * (hi_[i] + lo_[i]) : hi_ok ? hi_[i] : lo_ok ? lo_[i] : 0.0;
            half_[i] = both ? 0.5 * (hi_[i] - lo_[i]) : 0.0;
            if (hi_ok && !lo_ok) pos_.push_back(i);
            if (lo_ok && !hi_ok) neg_.push_back(i);
            if (!lo_ok && !hi_ok) free_.push_back(i);
        }
        tol_ = tol;
    }

    bool holds(const Vec &x, const Vec &z) {
        for (isize i : pos_)
            if (z[i] < -tol_) return false;
        for (isize i : neg_)
            if (z[i] > tol_) return false;
        for (isize i : free_)
            if (std::fabs(z[i]) > tol_) return false;
        v_.head(n_c_).noalias() = c_ * x;
        if (v_.size() > n_c_) v_.tail(x.size()) = x;
        double gap = z.dot(a_ - v_) + z.cwiseAbs().dot(half_);
        return gap <= kGapTol;
    }

  private:
    RowMat c_;
    isize n_c_ = 0;
    Vec lo_, hi_, a_, half_, v_;
    std::vector<isize> pos_, neg_, free_;
    double tol_ = 0.0;
};

// ------------------------------------------------------------------------------- policy QP
// wair.control.qp.ProxQp on a dense QP: the first solve and the one after forget() are cold;
// a warm solve that fails is repeated cold, with the proximal parameters and penalties reset
// to their defaults; "solved" counts only with the certificate. No rescue here: the caller's.
class PolicyQp {
  public:
    PolicyQp(isize n, isize n_eq, isize n_in, bool box, const SettingList &settings,
             const wair_qp_policy &policy)
        : qp_(n, n_eq, n_in, box), policy_(policy), box_(box) {
        for (const auto &s : settings) apply_setting(qp_.settings, s.first, s.second);
        cold_ = policy.cold_guess == WAIR_COLD_NONE ? pq::InitialGuessStatus::NO_INITIAL_GUESS
                                                    : pq::InitialGuessStatus::EQUALITY_CONSTRAINED_INITIAL_GUESS;
        qp_.settings.initial_guess = cold_;
    }

    // The whole QP (row-major matrices; NULL: absent). Certifies against C, l, u and the box.
    void init(const double *h, const double *g, const double *a, const double *b, const double *c,
              const double *l, const double *u, const double *l_box, const double *u_box) {
        isize n = qp_.model.dim, n_eq = qp_.model.n_eq, n_in = qp_.model.n_in;
        qp_.init(mat(h, n, n), vec(g, n), mat(a, n_eq, n), vec(b, n_eq), mat(c, n_in, n), vec(l, n_in),
                 vec(u, n_in), box_ ? vec(l_box, n) : OptVec(nullopt), box_ ? vec(u_box, n) : OptVec(nullopt),
                 true);
        c_ = c ? RowMat(Eigen::Map<const RowMat>(c, n_in, n)) : RowMat::Zero(n_in, n);
        l_ = l ? Vec(Eigen::Map<const Vec>(l, n_in)) : Vec::Constant(n_in, -INFINITY);
        u_ = u ? Vec(Eigen::Map<const Vec>(u, n_in)) : Vec::Constant(n_in, INFINITY);
        if (box_) {
            l_box_ = Eigen::Map<const Vec>(l_box, n);
            u_box_ = Eigen::Map<const Vec>(u_box, n);
        }
        certify_against_current();
        fresh_ = true;
        forget();
    }

    // The parts that changed (NULL: unchanged); ProxSuite's update, by default without re-equilibrating.
    void update(const double *h, const double *g, const double *a, const double *b, const double *c,
                const double *l, const double *u, const double *l_box, const double *u_box,
                bool update_preconditioner = false) {
        isize n = qp_.model.dim, n_eq = qp_.model.n_eq, n_in = qp_.model.n_in;
        qp_.update(mat(h, n, n), vec(g, n), mat(a, n_eq, n), vec(b, n_eq), mat(c, n_in, n), vec(l, n_in),
                   vec(u, n_in), vec(l_box, n), vec(u_box, n), update_preconditioner);
        if (c || l || u || l_box || u_box) {
            if (c) c_ = Eigen::Map<const RowMat>(c, n_in, n);
            if (l) l_ = Eigen::Map<const Vec>(l, n_in);
            if (u) u_ = Eigen::Map<const Vec>(u, n_in);
            if (l_box) l_box_ = Eigen::Map<const Vec>(l_box, n);
            if (u_box) u_box_ = Eigen::Map<const Vec>(u_box, n);
            certify_against_current();
        }
    }

    void forget() {
        qp_.settings.initial_guess = cold_;
        warm_ = false;
    }

    // Warm, then cold; the status of the last pass (WAIR_SOLVED only if certified).
    int solve() {
        if (!warm_) return cold_solve(0);
        if (policy_.warm_max_iter > 0) qp_.settings.max_iter = policy_.warm_max_iter;
        qp_.solve();
        fresh_ = false;
        const auto &info = qp_.results.info;
        if (info.status == pq::QPSolverOutput::PROXQP_SOLVED && certificate_.holds(x(), z())) {
            iterations_ = static_cast<int>(info.iter);
            return WAIR_SOLVED;
        }
        forget();
        return cold_solve(info.iter);
    }

    const Vec &x() const { return qp_.results.x; }
    const Vec &z() const { return qp_.results.z; }
    int iterations() const { return iterations_; }
    bool box() const { return box_; }

  private:
    int cold_solve(isize iterations) {
        auto &s = qp_.settings;
        if (policy_.warm_max_iter > 0) s.max_iter = policy_.max_iter;
        if (!fresh_) {
            // Cold in every respect: a failed solve leaves the penalties where it stopped.
            qp_.update(OptMat(nullopt), OptVec(nullopt), OptMat(nullopt), OptVec(nullopt), OptMat(nullopt),
                       OptVec(nullopt), OptVec(nullopt), OptVec(nullopt), OptVec(nullopt), false, s.default_rho,
                       s.default_mu_eq, s.default_mu_in);
        }
        fresh_ = false;
        qp_.solve();
        const auto &info = qp_.results.info;
        iterations_ = static_cast<int>(iterations + info.iter);
        bool certified = certificate_.holds(x(), z());
        if (info.status == pq::QPSolverOutput::PROXQP_SOLVED && certified) {
            s.initial_guess = pq::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
            warm_ = true;
            return WAIR_SOLVED;
        }
        return certified ? status_of(info.status) : WAIR_UNCERTIFIED;
    }

    void certify_against_current() {
        certificate_.set(c_, l_, u_, box_ ? &l_box_ : nullptr, box_ ? &u_box_ : nullptr, policy_.certificate_tol);
    }

    static OptMat mat(const double *p, isize rows, isize cols) {
        if (!p) return nullopt;
        return MatRef(Eigen::Map<const RowMat>(p, rows, cols));
    }
    static OptVec vec(const double *p, isize n) {
        if (!p) return nullopt;
        return VecRef(Eigen::Map<const Vec>(p, n));
    }

    pq::dense::QP<double> qp_;
    wair_qp_policy policy_;
    bool box_;
    pq::InitialGuessStatus cold_;
    bool warm_ = false, fresh_ = true;
    int iterations_ = 0;
    RowMat c_;
    Vec l_, u_, l_box_, u_box_;
    Certificate certificate_;
};

// One linearisation's QP data (wair.control.condensing.Model, dense form).
struct Model {
    double xi = 0.0, ly = 0.0;  // the point: x_com - x_cop (m), lambda_y (N)
    RowMat hess, m;             // nu x nu, nu x (nu + 4)
    double m_norm = 0.0;        // Frobenius norm of m, as NumPy's (sqrt of the sum of squares)
    bool finite = true;
};

bool valid(const wair_mpc_config &c) {
    bool ok = c.horizon >= 1 && c.horizon <= 100000 && c.mu > 0 && c.check_tol > 0 && c.lambda_grid > 0;
    ok = ok && c.lambda_min >= 0 && c.lambda_x_max >= 0 && c.lambda_y_max >= 0;
    ok = ok && std::isfinite(c.mu) && std::isfinite(c.check_tol) && std::isfinite(c.lambda_grid);
    ok = ok && std::isfinite(c.lambda_min) && std::isfinite(c.lambda_x_max) && std::isfinite(c.lambda_y_max);
    ok = ok && c.relinearise_dlambda >= 0 && c.relinearise_dx >= 0;  // inf allowed, NaN not
    ok = ok && (c.linearise_about == WAIR_ABOUT_COP || c.linearise_about == WAIR_ABOUT_STATE);
    ok = ok && c.policy.max_iter >= 1 && c.policy.certificate_tol >= 0;
    ok = ok && (c.qp_solver == WAIR_QP_PROXSUITE || (c.qp_solver == WAIR_QP_DAQP && c.daqp_primal_tol > 0));
    return ok && (c.policy.cold_guess == WAIR_COLD_NONE || c.policy.cold_guess == WAIR_COLD_EQUALITY_CONSTRAINED);
}

}  // namespace

// ----------------------------------------------------------------------------------- the MPC
struct wair_mpc {
    explicit wair_mpc(const wair_mpc_config &config) : cfg(config), n(config.horizon), nu(2 * config.horizon) {
        cone = RowMat::Zero(nu, nu);
        for (int k = 0; k < n; k++) {
            cone(2 * k, 2 * k) = 1.0;
            cone(2 * k, 2 * k + 1) = -cfg.mu;
            cone(2 * k + 1, 2 * k) = -1.0;
            cone(2 * k + 1, 2 * k + 1) = -cfg.mu;
        }
        cone_l = Vec::Constant(nu, -INFINITY);
        cone_u = Vec::Zero(nu);
        lb.resize(nu);
        ub.resize(nu);
        for (int k = 0; k < n; k++) {
            lb[2 * k] = -cfg.lambda_x_max;
            lb[2 * k + 1] = cfg.lambda_min;
            ub[2 * k] = cfg.lambda_x_max;
            ub[2 * k + 1] = cfg.lambda_y_max;
        }
        w.resize(nu + 4);
        g.resize(nu);
        plan.resize(nu);
        reset(nullptr);
    }

    void reset(const double *last_force) {
        qp.reset();
        daqp.reset();
        xi_lin = ly_lin = kNan;
        u_last[0] = last_force ? last_force[0] : 0.0;
        u_last[1] = last_force ? last_force[1] : cfg.lambda_min;
        has_plan = false;
        plan_age = 0;
        has_g = false;
        model = nullptr;
        model_key = -1;
        awaiting = false;
    }

    int step(const double *x0, const double *x_ref, double x_cop, double *plan_out, wair_mpc_result *out) {
        awaiting = false;
        w[0] = x0[0];
        w[1] = x0[1];
        std::memcpy(w.data() + 2, x_ref, sizeof(double) * nu);
        w[2 + nu] = x_cop;
        w[3 + nu] = 1.0;
        out->iterations = 0;
        out->relinearised = 0;
        out->fallback = WAIR_FALLBACK_NONE;
        int status;
        try {
            status = solve_qp(out);
        } catch (...) {  // ProxSuite's exceptions (bad sizes, no memory) are a failed step
            qp.reset();
            daqp.reset();
            status = WAIR_UNKNOWN;
        }
        if (status == WAIR_NEED_MODEL || status == WAIR_NEED_RESCUE) {
            out->status = status;
            out->model_key = status == WAIR_NEED_MODEL ? out->model_key : model_key;
            return status;
        }
        return finish(status, plan_out, out);
    }

    int resume(int status, const double *u, int iterations, double *plan_out, wair_mpc_result *out) {
        if (!awaiting) return -1;
        awaiting = false;
        out->iterations = await_iterations + iterations;
        out->relinearised = await_relin;
        if (status != WAIR_SOLVED && status != WAIR_OVERFLOW) status = WAIR_UNSOLVED;
        bool ok = status == WAIR_SOLVED && u && admissible(u[0], u[1]);
        if (ok) std::memcpy(plan.data(), u, sizeof(double) * nu);  // the new plan (saved in finish)
        out->fallback = ok ? WAIR_FALLBACK_ACTIVE_SET : WAIR_FALLBACK_NONE;
        if (status == WAIR_SOLVED && !ok) status = u && std::isfinite(u[0] + u[1]) ? WAIR_CONSTRAINT_VIOLATION : WAIR_NOT_FINITE;
        return finish(status, plan_out, out);
    }

    // Mpc._step up to the plan: the status (the plan replaced by the solution when it is admissible).
    int solve_qp(wair_mpc_result *out) {
        if (cfg.lambda_min > cfg.lambda_y_max) return WAIR_INFEASIBLE_BOUNDS;
        double size = norm(w.data(), nu + 4);
        if (!std::isfinite(size) && !all_finite(w.data(), nu + 4)) return WAIR_NOT_FINITE;
        double xi0 = w[0] - w[2 + nu];
        bool cop = cfg.linearise_about == WAIR_ABOUT_COP;
        double dx = cop ? INFINITY : cfg.relinearise_dx;
        // The point is NaN before the first solve, so "not <=" is true then.
        bool relin = !(std::fabs(u_last[1] - ly_lin) <= cfg.relinearise_dlambda + kDriftTie &&
                       (dx == INFINITY || std::fabs(xi0 - xi_lin) <= dx));
        out->relinearised = relin;
        if (relin) {
            int need = relinearise(xi0, out);
            if (need != WAIR_SOLVED) return need;
        }
        if (!(size * model->m_norm < kHuge)) return WAIR_OVERFLOW;
        g.noalias() = model->m * w;
        has_g = true;
        const bool exact = cfg.qp_solver == WAIR_QP_DAQP;
        int status = exact ? solve_daqp() : solve_proxsuite(relin);
        const double *x = exact ? wair_daqp_x(daqp.get()) : qp->x().data();
        out->iterations = exact ? wair_daqp_iterations(daqp.get()) : qp->iterations();
        bool ok = status == WAIR_SOLVED && admissible(x[0], x[1]);
        if (!ok && !exact) {
            qp->forget();  // the next solve starts cold: a failed iterate is no warm start
            if (cfg.rescue) {
                awaiting = true;
                await_iterations = out->iterations;
                await_relin = out->relinearised;
                return WAIR_NEED_RESCUE;
            }
        }
        if (status == WAIR_SOLVED && !ok) return std::isfinite(x[0] + x[1]) ? WAIR_CONSTRAINT_VIOLATION : WAIR_NOT_FINITE;
        if (ok) plan = Eigen::Map<const Vec>(x, nu);
        return status;
    }

    int solve_proxsuite(bool relin) {
        if (!qp) {
            qp.reset(new PolicyQp(nu, 0, nu, true, settings, cfg.policy));
            qp->init(model->hess.data(), g.data(), nullptr, nullptr, cone.data(), cone_l.data(), cone_u.data(),
                     lb.data(), ub.data());
        } else {
            qp->update(relin ? model->hess.data() : nullptr, g.data(), nullptr, nullptr, nullptr, nullptr, nullptr,
                       nullptr, nullptr);
        }
        return qp->solve();
    }

    // DAQP (wair_daqp): the Hessian, the cone and the bounds given again only when the model switched.
    int solve_daqp() {
        if (!daqp) {
            daqp.reset(wair_daqp_create(nu, nu, cfg.daqp_primal_tol));
            if (!daqp) throw std::bad_alloc();
            daqp_stale = true;
        }
        const bool fresh = daqp_stale;
        daqp_stale = false;
        return wair_daqp_solve(daqp.get(), fresh ? model->hess.data() : nullptr, g.data(), fresh ? cone.data() : nullptr,
                               fresh ? cone_l.data() : nullptr, fresh ? cone_u.data() : nullptr,
                               fresh ? lb.data() : nullptr, fresh ? ub.data() : nullptr);
    }

    // Mpc._relinearise: switch to the model about the current point; WAIR_OVERFLOW if it is not
    // finite (the current one is kept), WAIR_NEED_MODEL if it was not given.
    int relinearise(double xi0, wair_mpc_result *out) {
        double ly = u_last[1];
        long key;
        if (cfg.linearise_about == WAIR_ABOUT_COP) {
            key = static_cast<long>(std::nearbyint(ly / cfg.lambda_grid));
        } else {  // the model last given, if it is about this point
            auto pending = models.find(pending_key);
            bool given = pending != models.end() && pending->second.xi == xi0 && pending->second.ly == ly;
            key = given ? pending_key : -1;
        }
        auto found = key >= 0 ? models.find(key) : models.end();
        if (found == models.end()) {
            out->model_key = key;
            out->model_xi = cfg.linearise_about == WAIR_ABOUT_COP ? 0.0 : xi0;
            out->model_lambda_y = ly;
            return WAIR_NEED_MODEL;
        }
        if (!found->second.finite) return WAIR_OVERFLOW;
        if (cfg.linearise_about == WAIR_ABOUT_STATE && model_key >= 0 && model_key != key) models.erase(model_key);
        model = &found->second;
        daqp_stale = true;
        model_key = key;
        xi_lin = model->xi;
        ly_lin = model->ly;
        return WAIR_SOLVED;
    }

    // Mpc.solve after the step: keep the plan, or fall back (Mpc._fallback); the applied force.
    int finish(int status, double *plan_out, wair_mpc_result *out) {
        double lx, ly;
        if (status == WAIR_SOLVED) {
            has_plan = true;
            plan_age = 0;
            lx = plan[0];
            ly = plan[1];
            std::memcpy(plan_out, plan.data(), sizeof(double) * nu);
        } else {
            plan_age += 1;
            const double *u = has_plan && plan_age < n ? &plan[2 * plan_age] : u_last;
            out->fallback = has_plan && plan_age < n ? WAIR_FALLBACK_PLAN : WAIR_FALLBACK_HOLD;
            lx = u[0];
            ly = u[1];
            project(lx, ly);
            for (int i = 0; i < nu; i++) plan_out[i] = kNan;
        }
        u_last[0] = out->u0[0] = lx;
        u_last[1] = out->u0[1] = ly;
        out->status = status;
        out->model_key = model_key;
        return status;
    }

    // ForceLimits.admissible: the bounds and the cone to check_tol (false for NaN).
    bool admissible(double lx, double ly) const {
        double tol = cfg.check_tol;
        return cfg.lambda_min - tol <= ly && ly <= cfg.lambda_y_max + tol && std::fabs(lx) <= cfg.lambda_x_max + tol &&
               std::fabs(lx) <= cfg.mu * ly + tol;
    }

    // ForceLimits.project: lambda_y onto its bounds first, then lambda_x onto the cone and its bound.
    void project(double &lx, double &ly) const {
        if (!(std::isfinite(lx) && std::isfinite(ly))) {
            lx = 0.0;
            ly = cfg.lambda_min;
        }
        ly = std::max(std::min(ly, cfg.lambda_y_max), cfg.lambda_min);
        double lx_max = std::min(cfg.lambda_x_max, cfg.mu * ly);
        lx = std::min(std::max(lx, -lx_max), lx_max);
    }

    // The 2-norm of x without overflow on the way (math.hypot's): inf only if it is beyond float64.
    static double norm(const double *x, isize len) {
        double scale = 0.0;
        for (isize i = 0; i < len; i++) scale = std::max(scale, std::fabs(x[i]));
        if (scale == 0.0 || !std::isfinite(scale)) return scale;
        double sum = 0.0;
        for (isize i = 0; i < len; i++) sum += (x[i] / scale) * (x[i] / scale);
        return scale * std::sqrt(sum);
    }

    int set_model(long key, double xi, double ly, const double *hess, const double *m) {
        if (key < 0) return -1;
        Model model_in;
        model_in.xi = xi;
        model_in.ly = ly;
        model_in.hess = Eigen::Map<const RowMat>(hess, nu, nu);
        model_in.m = Eigen::Map<const RowMat>(m, nu, nu + 4);
        model_in.m_norm = std::sqrt(model_in.m.squaredNorm());
        model_in.finite = model_in.hess.allFinite() && model_in.m.allFinite() && std::isfinite(xi) && std::isfinite(ly);
        if (cfg.linearise_about == WAIR_ABOUT_STATE) {
            // At most the model in use and the one asked for.
            if (pending_key >= 0 && pending_key != model_key && pending_key != key) models.erase(pending_key);
            pending_key = key;
        }
        if (key == model_key) {  // the model in use is replaced: re-linearise at the next step
            model = nullptr;
            model_key = -1;
            xi_lin = ly_lin = kNan;
        }
        models[key] = std::move(model_in);
        return 0;
    }

    wair_mpc_config cfg;
    int n, nu;
    SettingList settings;
    RowMat cone;
    Vec cone_l, cone_u, lb, ub;
    std::unordered_map<long, Model> models;  // by key: the grid (cop), or the models in use and asked for (state)
    long pending_key = -1;                   // the model last given (state)
    const Model *model = nullptr;            // in use
    long model_key = -1;
    std::unique_ptr<PolicyQp> qp;            // qp_solver WAIR_QP_PROXSUITE
    struct DaqpFree {
        void operator()(wair_daqp *p) const { wair_daqp_free(p); }
    };
    std::unique_ptr<wair_daqp, DaqpFree> daqp;  // qp_solver WAIR_QP_DAQP
    bool daqp_stale = true;                  // DAQP's Hessian is not the model's (switched since)
    double xi_lin = kNan, ly_lin = kNan;     // the linearisation point: m (COP frame), N
    double u_last[2] = {0.0, 0.0};           // the last applied force, N
    Vec plan;                                // the last successful plan (or this step's solution), N
    bool has_plan = false;
    int plan_age = 0;                        // steps since that plan was computed
    Vec w, g;                                // w = [x_0, Z_ref, x_cop, 1]; g = M w
    bool has_g = false;
    bool awaiting = false;                   // a step waits for its rescue (wair_mpc_resume)
    int await_iterations = 0, await_relin = 0;
};

// A dense QP with the policy, for the C API's wair_qp.
struct wair_qp {
    wair_qp(long n, long n_eq, long n_in, bool box, const SettingList &settings, const wair_qp_policy &policy)
        : qp(n, n_eq, n_in, box, settings, policy) {}
    PolicyQp qp;
};

// ------------------------------------------------------------------------------------- C API
extern "C" {

wair_qp *wair_qp_create(long n, long n_eq, long n_in, int box, const wair_qp_policy *policy,
                        const char *const *names, const double *values, int count) {
    if (!policy || n < 1 || n_eq < 0 || n_in < 0 || count < 0 || (count && (!names || !values))) return nullptr;
    if (policy->max_iter < 1 || !(policy->certificate_tol >= 0)) return nullptr;
    try {
        SettingList settings;
        for (int i = 0; i < count; i++) {
            if (!wair_qp_setting_valid(names[i], values[i])) return nullptr;
            settings.emplace_back(names[i], values[i]);
        }
        return new wair_qp(n, n_eq, n_in, box != 0, settings, *policy);
    } catch (...) {
        return nullptr;
    }
}

void wair_qp_free(wair_qp *qp) { delete qp; }

int wair_qp_init(wair_qp *qp, const double *h, const double *g, const double *a, const double *b,
                 const double *c, const double *l, const double *u, const double *l_box,
                 const double *u_box) {
    if (!qp || !h || !g || (qp->qp.box() && !(l_box && u_box))) return -1;
    try {
        qp->qp.init(h, g, a, b, c, l, u, l_box, u_box);
    } catch (...) {
        return -1;
    }
    return 0;
}

int wair_qp_update(wair_qp *qp, const double *h, const double *g, const double *a, const double *b,
                   const double *c, const double *l, const double *u, const double *l_box,
                   const double *u_box, int update_preconditioner) {
    if (!qp) return -1;
    try {
        qp->qp.update(h, g, a, b, c, l, u, l_box, u_box, update_preconditioner != 0);
    } catch (...) {
        return -1;
    }
    return 0;
}

int wair_qp_solve(wair_qp *qp) {
    if (!qp) return WAIR_UNKNOWN;
    try {
        return qp->qp.solve();
    } catch (...) {
        qp->qp.forget();
        return WAIR_UNKNOWN;
    }
}

void wair_qp_forget(wair_qp *qp) {
    if (qp) qp->qp.forget();
}

const double *wair_qp_x(const wair_qp *qp) { return qp ? qp->qp.x().data() : nullptr; }

int wair_qp_iterations(const wair_qp *qp) { return qp ? qp->qp.iterations() : 0; }

wair_mpc *wair_mpc_create(const wair_mpc_config *config) {
    if (!config || !valid(*config)) return nullptr;
    try {
        return new wair_mpc(*config);
    } catch (...) {
        return nullptr;
    }
}

void wair_mpc_free(wair_mpc *mpc) { delete mpc; }

int wair_qp_setting_valid(const char *name, double value) {
    if (!name) return 0;
    pq::Settings<double> probe;
    try {
        return apply_setting(probe, name, value);
    } catch (...) {
        return 0;
    }
}

int wair_mpc_set_setting(wair_mpc *mpc, const char *name, double value) {
    if (!mpc || !wair_qp_setting_valid(name, value)) return -1;
    try {
        mpc->settings.emplace_back(name, value);
    } catch (...) {
        return -1;
    }
    return 0;
}

int wair_mpc_set_model(wair_mpc *mpc, long key, double xi, double lambda_y, const double *hess, const double *m) {
    if (!mpc || !hess || !m) return -1;
    try {
        return mpc->set_model(key, xi, lambda_y, hess, m);
    } catch (...) {
        return -1;
    }
}

void wair_mpc_reset(wair_mpc *mpc, const double *last_force) {
    if (mpc) mpc->reset(last_force);
}

int wair_mpc_step(wair_mpc *mpc, const double *x0, const double *x_ref, double x_cop, double *plan,
                  wair_mpc_result *out) {
    if (!mpc || !x0 || !x_ref || !plan || !out) return -1;
    return mpc->step(x0, x_ref, x_cop, plan, out);
}

int wair_mpc_resume(wair_mpc *mpc, int status, const double *u, int iterations, double *plan,
                    wair_mpc_result *out) {
    if (!mpc || !plan || !out) return -1;
    return mpc->resume(status, u, iterations, plan, out);
}

const double *wair_mpc_linear_term(const wair_mpc *mpc) { return mpc && mpc->has_g ? mpc->g.data() : nullptr; }

int wair_mpc_horizon(const wair_mpc *mpc) { return mpc ? mpc->n : 0; }

const char *wair_status_name(int status) {
    static const char *const names[WAIR_STATUS_COUNT] = {
        "solved", "max_iter", "primal_infeasible", "dual_infeasible", "closest_primal_feasible", "not_run",
        "uncertified", "unknown", "not_finite", "overflow", "infeasible_bounds", "constraint_violation",
        "unsolved", "need_model", "need_rescue", "singular", "cycling", "nonconvex"};
    return status >= 0 && status < WAIR_STATUS_COUNT ? names[status] : "?";
}

const char *wair_fallback_name(int fallback) {
    static const char *const names[WAIR_FALLBACK_COUNT] = {"", "active_set", "plan", "hold"};
    return fallback >= 0 && fallback < WAIR_FALLBACK_COUNT ? names[fallback] : "?";
}

}  // extern "C"
