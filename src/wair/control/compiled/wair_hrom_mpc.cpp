/* wair_hrom_mpc.cpp: the HROM MPC step of wair_hrom_mpc.h. Eigen for the small dense products; the
 * QP is wair_mpc.h's wair_qp (ProxSuite stays in wair_mpc.cpp, its one translation unit); the exact
 * discretisation is src/wair/kernels/zoh.c's wair_zoh_series, the linearisation the generated C.
 * What each part does, and why, is the Python reference's, mirrored operation for operation:
 *
 *   wair_hrom_mpc::run      HromMpc._step (checks, models, condensing, terminal weight: wair_dare.cpp, solve)
 *   step_models, condense   HromMpc.models / step_model, PredictionQp.condense
 *   build_qp                PredictionQp.solve (dense form) and state_bounds
 *   accept                  HromMpc._step after the solve (InputLimits.admissible, the plan)
 *   finish, clip            HromMpc.solve (fallback "plan" / "hold"), HromMpc._clipped (FanCone.clip)
 */
#include "wair_hrom_mpc.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop

extern "C" {
#include "zoh.h"
}

namespace {

constexpr int NX = WAIR_HROM_NX, NU = WAIR_HROM_NU, NV = WAIR_HROM_NV;
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
constexpr double kHuge = 1e100;  // predictions beyond it: WAIR_OVERFLOW (hrom_mpc._HUGE)
constexpr double kRowInfinity = 1e20;  // the absent lower bound of the input rows (hrom_mpc_qp._INF)

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vec = Eigen::VectorXd;
using MatX = Eigen::Matrix<double, NX, NX, Eigen::RowMajor>;
using MatXV = Eigen::Matrix<double, NX, NV, Eigen::RowMajor>;
using MatXU = Eigen::Matrix<double, NX, NU, Eigen::RowMajor>;
using MatUV = Eigen::Matrix<double, NU, NV, Eigen::RowMajor>;
using VecX = Eigen::Matrix<double, NX, 1>;
using VecV = Eigen::Matrix<double, NV, 1>;
using Map = Eigen::Map<const RowMat>;

// One step model x_{k+1} = F x_k + G v_k + g of a (stance, footholds) of the horizon.
struct StepModel {
    int a = 0, b = 0;
    const double *feet = nullptr;
    MatX f;
    MatXV g;
    VecX c;
};

bool finite(const double *x, long n) {
    for (long i = 0; i < n; i++)
        if (!std::isfinite(x[i])) return false;
    return true;
}

// Whether every |entry| < kHuge (false for NaN), as `np.abs(a).max() < _HUGE`.
bool bounded(const double *x, long n) {
    for (long i = 0; i < n; i++)
        if (!(std::fabs(x[i]) < kHuge)) return false;
    return true;
}

bool valid(const wair_hrom_mpc_config &c) {
    bool ok = c.horizon >= 1 && c.horizon <= 10000 && c.dt > 0 && std::isfinite(c.dt) && c.n_blocks >= 1;
    ok = ok && c.block_lengths && c.n_rows >= 0 && (c.n_rows == 0 || c.rows) && c.linearise;
    ok = ok && c.params && c.n_params >= 0 && (c.terminal == WAIR_TERMINAL_LQR || c.terminal == WAIR_TERMINAL_STAGE);
    ok = ok && c.n_settings >= 0 && (c.n_settings == 0 || (c.setting_names && c.setting_values));
    ok = ok && c.check_tol >= 0 && c.policy.max_iter >= 1 && c.policy.certificate_tol >= 0;
    ok = ok && (c.qp_solver == WAIR_QP_PROXSUITE || (c.qp_solver == WAIR_QP_DAQP && c.daqp_primal_tol > 0));
    if (!ok) return false;
    long total = 0;
    for (int i = 0; i < c.n_blocks; i++) {
        if (c.block_lengths[i] < 1) return false;
        total += c.block_lengths[i];
    }
    double reals[] = {c.pitch_min, c.pitch_max, c.roll_bound, c.cos_pitch_min, c.foot_force_min,
                      c.fan_deflection, c.fan_t_max};
    return total == c.horizon && finite(reals, 7) && finite(c.r_ws, 9) && finite(c.q_stage, 144) &&
           finite(c.r_step, NV) && finite(c.w_step, NV) && !std::isnan(c.check_tol);
}

}  // namespace

struct wair_hrom_mpc {
    explicit wair_hrom_mpc(const wair_hrom_mpc_config &config)
        : cfg(config), n(config.horizon), nb(config.n_blocks), nv(NV * config.n_blocks),
          n_in(config.n_rows * config.n_blocks + 2 * config.horizon) {
        params.assign(cfg.params, cfg.params + cfg.n_params);
        cfg.params = params.data();
        for (int i = 0; i < nb; i++)
            for (int j = 0; j < cfg.block_lengths[i]; j++) block_of.push_back(i);
        lengths.assign(cfg.block_lengths, cfg.block_lengths + nb);
        cfg.block_lengths = lengths.data();
        for (int i = 0; i < cfg.n_settings; i++) {
            setting_names.emplace_back(cfg.setting_names[i]);
            setting_values.push_back(cfg.setting_values[i]);
        }
        for (const auto &s : setting_names) name_ptrs.push_back(s.c_str());
        r_ws = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(cfg.r_ws);
        q_stage = Eigen::Map<const MatX>(cfg.q_stage);
        // The constant parts of the QP: the input rows (one block's, on the diagonal), their bounds,
        // the box, the diagonal of R and w (each step's weights times its block's length).
        c_rows = RowMat::Zero(n_in, nv);
        l_rows = Vec::Zero(n_in);
        u_rows = Vec::Zero(n_in);
        box_lo.resize(nv);
        box_hi.resize(nv);
        r_diag.resize(nv);
        w_lin.resize(nv);
        Map step_rows(cfg.rows, cfg.n_rows, NV);
        for (int i = 0; i < nb; i++) {
            if (cfg.n_rows) c_rows.block(cfg.n_rows * i, NV * i, cfg.n_rows, NV) = step_rows;
            for (int j = 0; j < NV; j++) {
                box_lo[NV * i + j] = cfg.lo[j];
                box_hi[NV * i + j] = cfg.hi[j];
                r_diag[NV * i + j] = cfg.r_step[j] * lengths[i];
                w_lin[NV * i + j] = cfg.w_step[j] * lengths[i];
            }
        }
        l_rows.head(cfg.n_rows * nb).setConstant(-kRowInfinity);
        models.resize(n);
        model_of.resize(n);
        gamma = RowMat::Zero(NX * n, nv);
        wg = RowMat::Zero(NX * n, nv);
        z.resize(NX * n);
        we.resize(NX * n);
        h.resize(nv, nv);
        g.resize(nv);
        w.resize(nv);
        plan.resize(n * NV);
        last_plan.resize(n * NV);
        predicted.resize(n * NX);
        reset();
    }

    ~wair_hrom_mpc() {
        wair_qp_free(qp);
        wair_daqp_free(daqp);
    }

    void reset() {
        wair_qp_free(qp);
        qp = nullptr;
        wair_daqp_free(daqp);
        daqp = nullptr;
        has_qp_data = false;
        std::memset(terminal_known, 0, sizeof terminal_known);
        has_plan = false;
        plan_age = 0;
        last.setZero();
        last[2] = last[5] = cfg.foot_force_min;
        awaiting = false;
    }

    // E (24 x 18): u = E v for the step variables v of the stance pair (a, b) (HromMpc.selection).
    MatUV selection(int a, int b) const {
        MatUV e = MatUV::Zero();
        e.block<3, 3>(3 * a, 0) = r_ws;
        e.block<3, 3>(3 * b, 3) = r_ws;
        e.block<12, 12>(12, 6).setIdentity();
        return e;
    }

    int step(const double *x, const double *refs, const int *stances, const double *feet, double *plan_out,
             double *pred_out, wair_hrom_mpc_result *out) {
        awaiting = false;
        stance0[0] = stances[0];
        stance0[1] = stances[1];
        out->iterations = 0;
        out->fallback = WAIR_FALLBACK_NONE;
        int status = run(x, refs, stances, feet, out);
        if (status == WAIR_NEED_RESCUE) {
            out->status = status;
            return status;
        }
        return finish(status, plan_out, pred_out, out);
    }

    int resume(int status, const double *w_exact, int iterations, double *plan_out, double *pred_out,
               wair_hrom_mpc_result *out) {
        if (!awaiting) return -1;
        awaiting = false;
        wair_qp_forget(qp);  // ProxQp.solve_exact: the next ProxSuite solve is cold
        out->iterations = await_iterations + iterations;
        out->fallback = WAIR_FALLBACK_NONE;
        if (!w_exact) status = status == WAIR_SOLVED ? WAIR_UNSOLVED : status;
        else w = Eigen::Map<const Vec>(w_exact, nv);
        return finish(accept(status, true, out), plan_out, pred_out, out);
    }

    // HromMpc._step up to the plan: the status (the plan and prediction written when solved).
    int run(const double *x0, const double *refs, const int *stances, const double *feet, wair_hrom_mpc_result *out) {
        if (!(finite(x0, NX) && finite(refs, NX * n) && finite(feet, NX * n))) return WAIR_NOT_FINITE;
        if (std::fabs(std::cos(x0[4])) < cfg.cos_pitch_min) return WAIR_SINGULAR;
        if (!step_models(x0, stances, feet)) return WAIR_NOT_FINITE;
        condense(x0);
        if (!(bounded(z.data(), z.size()) && bounded(gamma.data(), gamma.size()))) return WAIR_OVERFLOW;
        const StepModel &end = models[model_of[n - 1]];
        const MatX *terminal = &q_stage;
        if (cfg.terminal == WAIR_TERMINAL_LQR) {
            MatX &p = terminal_weight[end.a][end.b];
            if (!terminal_known[end.a][end.b] &&
                wair_dare(NX, NV, end.f.data(), end.g.data(), q_stage.data(), cfg.r_step, p.data(), nullptr) != 0)
                p = q_stage;  // PredictionQp.terminal_weight: the stage weight where the equation fails
            terminal_known[end.a][end.b] = true;
            terminal = &p;
        }
        build_qp(x0, refs, *terminal);
        if (cfg.qp_solver == WAIR_QP_DAQP) {
            if (!daqp && !(daqp = wair_daqp_create(nv, n_in, cfg.daqp_primal_tol))) return WAIR_UNKNOWN;
            int status = wair_daqp_solve(daqp, h.data(), g.data(), c_rows.data(), l_rows.data(), u_rows.data(),
                                         box_lo.data(), box_hi.data());
            w = Eigen::Map<const Vec>(wair_daqp_x(daqp), nv);
            out->iterations = wair_daqp_iterations(daqp);
            return accept(status, false, out);
        }
        if (!solve_proxsuite()) return WAIR_UNKNOWN;
        int status = wair_qp_solve(qp);
        w = Eigen::Map<const Vec>(wair_qp_x(qp), nv);
        out->iterations = wair_qp_iterations(qp);
        if (status != WAIR_SOLVED && cfg.rescue) {
            awaiting = true;
            await_iterations = out->iterations;
            return WAIR_NEED_RESCUE;
        }
        return accept(status, false, out);
    }

    // The step models of the horizon about x0 and the last input, one per distinct (stance, feet).
    bool step_models(const double *x0, const int *stances, const double *feet) {
        int count = 0;
        double a[NX * NX], b[NX * NU], c[NX], work[3 * NX * NX];
        MatX phi;
        for (int k = 0; k < n; k++) {
            const int sa = stances[2 * k], sb = stances[2 * k + 1];
            const double *fk = feet + NX * k;
            int found = -1;
            for (int i = 0; i < count && found < 0; i++)
                if (models[i].a == sa && models[i].b == sb && std::memcmp(models[i].feet, fk, sizeof(double) * NX) == 0)
                    found = i;
            if (found < 0) {
                StepModel &m = models[count];
                m.a = sa;
                m.b = sb;
                m.feet = fk;
                MatUV e = selection(sa, sb);
                Eigen::Matrix<double, NU, 1> u = e * last;
                cfg.linearise(x0, u.data(), fk, cfg.params, a, b, c);
                if (!(finite(a, NX * NX) && finite(b, NX * NU) && finite(c, NX))) return false;
                if (wair_zoh_series(NX, a, cfg.dt, m.f.data(), phi.data(), work) != 0) {
                    m.f.setConstant(INFINITY);  // as wair.kernels.zoh_series: inf where it overflows
                    phi.setConstant(INFINITY);
                }
                MatXV be = Eigen::Map<const MatXU>(b) * e;
                m.g.noalias() = phi * be;
                m.c.noalias() = phi * Eigen::Map<const VecX>(c);
                found = count++;
            }
            model_of[k] = found;
        }
        return true;
    }

    // PredictionQp.condense: X = Gamma W + z over the horizon from x0.
    void condense(const double *x0) {
        VecX prev = Eigen::Map<const VecX>(x0);
        for (int k = 0; k < n; k++) {
            const StepModel &m = models[model_of[k]];
            auto rows = gamma.middleRows(NX * k, NX);
            if (k > 0)
                rows.noalias() = m.f * gamma.middleRows(NX * (k - 1), NX);
            else
                rows.setZero();
            rows.middleCols(NV * block_of[k], NV) += m.g;
            VecX next = m.f * prev + m.c;
            z.segment<NX>(NX * k) = next;
            prev = next;
        }
    }

    // PredictionQp.solve (dense) and state_bounds: the QP's data.
    void build_qp(const double *x0, const double *refs, const MatX &terminal) {
        for (int k = 0; k < n; k++) {
            const MatX &q = k == n - 1 ? terminal : q_stage;
            wg.middleRows(NX * k, NX).noalias() = q * gamma.middleRows(NX * k, NX);
            we.segment<NX>(NX * k).noalias() = q * (z.segment<NX>(NX * k) - Eigen::Map<const VecX>(refs + NX * k));
        }
        h.noalias() = gamma.transpose() * wg;
        h.diagonal() += r_diag;
        g.noalias() = gamma.transpose() * we;
        g += w_lin;
        const int top = cfg.n_rows * nb;
        const double roll_lo = std::min(-cfg.roll_bound, x0[3]), pitch_lo = std::min(cfg.pitch_min, x0[4]);
        const double roll_hi = std::max(cfg.roll_bound, x0[3]), pitch_hi = std::max(cfg.pitch_max, x0[4]);
        for (int k = 0; k < n; k++) {
            c_rows.row(top + 2 * k) = gamma.row(NX * k + 3);
            c_rows.row(top + 2 * k + 1) = gamma.row(NX * k + 4);
            l_rows[top + 2 * k] = roll_lo - z[NX * k + 3];
            l_rows[top + 2 * k + 1] = pitch_lo - z[NX * k + 4];
            u_rows[top + 2 * k] = roll_hi - z[NX * k + 3];
            u_rows[top + 2 * k + 1] = pitch_hi - z[NX * k + 4];
        }
        has_qp_data = true;
    }

    // ProxSuite's QP of build_qp's data, built at the first step, updated after.
    bool solve_proxsuite() {
        if (!qp) {
            qp = wair_qp_create(nv, 0, n_in, 1, &cfg.policy, name_ptrs.data(), setting_values.data(),
                                static_cast<int>(setting_values.size()));
            if (!qp) return false;
            return wair_qp_init(qp, h.data(), g.data(), nullptr, nullptr, c_rows.data(), l_rows.data(),
                                u_rows.data(), box_lo.data(), box_hi.data()) == 0;
        }
        return wair_qp_update(qp, h.data(), g.data(), nullptr, nullptr, c_rows.data(), l_rows.data(), u_rows.data(),
                              nullptr, nullptr, 0) == 0;
    }

    // HromMpc._step after the solve of `w`: admissibility, then the plan and prediction.
    int accept(int status, bool exact, wair_hrom_mpc_result *out) {
        if (status == WAIR_SOLVED && !admissible()) status = WAIR_CONSTRAINT_VIOLATION;
        if (status != WAIR_SOLVED) return status;
        out->fallback = exact ? WAIR_FALLBACK_ACTIVE_SET : WAIR_FALLBACK_NONE;
        for (int k = 0; k < n; k++) std::memcpy(&plan[NV * k], &w[NV * block_of[k]], sizeof(double) * NV);
        predicted.noalias() = gamma * w;
        predicted += z;
        return WAIR_SOLVED;
    }

    // InputLimits.admissible(w, check_tol): every box bound and input row (false with a NaN).
    bool admissible() const {
        double worst = -INFINITY;
        bool nan = false;
        for (int i = 0; i < nv; i++) {
            double v = std::max(box_lo[i] - w[i], w[i] - box_hi[i]);
            nan = nan || std::isnan(w[i]);
            worst = std::max(worst, v);
        }
        const int top = cfg.n_rows * nb;
        for (int i = 0; i < top; i++) worst = std::max(worst, c_rows.row(i).dot(w));
        return !nan && worst <= cfg.check_tol;
    }

    // HromMpc.solve after _step: keep the plan, or fall back; the applied input.
    int finish(int status, double *plan_out, double *pred_out, wair_hrom_mpc_result *out) {
        VecV v;
        if (status == WAIR_SOLVED) {
            last_plan = plan;
            has_plan = true;
            plan_age = 0;
            v = clip(&plan[0]);
            std::memcpy(plan_out, plan.data(), sizeof(double) * NV * n);
            std::memcpy(pred_out, predicted.data(), sizeof(double) * NX * n);
        } else {
            plan_age += 1;
            if (has_plan && plan_age < n) {
                v = clip(&last_plan[NV * plan_age]);
                out->fallback = WAIR_FALLBACK_PLAN;
            } else {
                v = last;
                out->fallback = WAIR_FALLBACK_HOLD;
            }
            std::fill(plan_out, plan_out + NV * n, kNan);
            std::fill(pred_out, pred_out + NX * n, kNan);
        }
        last = v;
        Eigen::Map<Eigen::Matrix<double, NU, 1>>(out->u) = selection(stance0[0], stance0[1]) * v;
        out->status = status;
        return status;
    }

    // HromMpc._clipped: the step variables `v` with each fan's thrust in its exact cone (FanCone.clip).
    VecV clip(const double *v) const {
        VecV out = Eigen::Map<const VecV>(v);
        if (cfg.fan_deflection >= kPi) return out;
        const double d = std::min(cfg.fan_deflection, 0.5 * kPi), t_max = cfg.fan_t_max;
        const bool cone = d < 0.5 * kPi;
        const double slope = cone ? std::tan(d) : 0.0;
        for (int i = 0; i < 4; i++) {
            double tx = out[6 + 3 * i], ty = out[7 + 3 * i], tz = std::max(out[8 + 3 * i], 0.0);
            const double lateral = std::hypot(tx, ty);
            if (cone && lateral > slope * tz) {
                tx = tx * (slope * tz / lateral);
                ty = ty * (slope * tz / lateral);
            }
            const double norm = std::sqrt(tx * tx + ty * ty + tz * tz);
            if (norm > t_max) {
                tx = tx * (t_max / norm);
                ty = ty * (t_max / norm);
                tz = tz * (t_max / norm);
            }
            out[6 + 3 * i] = tx;
            out[7 + 3 * i] = ty;
            out[8 + 3 * i] = tz;
        }
        return out;
    }

    wair_hrom_mpc_config cfg;
    int n, nb, nv, n_in;
    std::vector<double> params;
    std::vector<int> lengths, block_of;  // the blocks' lengths; step -> its block
    std::vector<std::string> setting_names;
    std::vector<const char *> name_ptrs;
    std::vector<double> setting_values;
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> r_ws;
    MatX q_stage;
    MatX terminal_weight[WAIR_HROM_LEGS][WAIR_HROM_LEGS];
    bool terminal_known[WAIR_HROM_LEGS][WAIR_HROM_LEGS];
    std::vector<StepModel> models;  // this step's distinct models
    std::vector<int> model_of;      // step -> its model
    RowMat gamma, wg, c_rows, h;
    Vec z, we, g, w, l_rows, u_rows, box_lo, box_hi, r_diag, w_lin;
    Vec plan, last_plan, predicted;  // this step's plan (N x 18) and prediction; the last success's plan
    VecV last;                       // the last applied step variables
    bool has_plan = false, has_qp_data = false, awaiting = false;
    int plan_age = 0, await_iterations = 0;
    int stance0[2] = {0, 1};
    wair_qp *qp = nullptr;      // qp_solver WAIR_QP_PROXSUITE
    wair_daqp *daqp = nullptr;  // qp_solver WAIR_QP_DAQP
};

// ------------------------------------------------------------------------------------- C API
extern "C" {

wair_hrom_mpc *wair_hrom_mpc_create(const wair_hrom_mpc_config *config) {
    if (!config || !valid(*config)) return nullptr;
    for (int i = 0; i < config->n_settings; i++)
        if (!wair_qp_setting_valid(config->setting_names[i], config->setting_values[i])) return nullptr;
    try {
        return new wair_hrom_mpc(*config);
    } catch (...) {
        return nullptr;
    }
}

void wair_hrom_mpc_free(wair_hrom_mpc *mpc) { delete mpc; }

void wair_hrom_mpc_reset(wair_hrom_mpc *mpc) {
    if (mpc) mpc->reset();
}

int wair_hrom_mpc_step(wair_hrom_mpc *mpc, const double *x, const double *refs, const int *stances,
                       const double *feet, double *plan, double *predicted, wair_hrom_mpc_result *out) {
    if (!mpc || !x || !refs || !stances || !feet || !plan || !predicted || !out) return -1;
    for (int i = 0; i < 2 * mpc->n; i++)
        if (stances[i] < 0 || stances[i] >= WAIR_HROM_LEGS) return -1;
    try {
        return mpc->step(x, refs, stances, feet, plan, predicted, out);
    } catch (...) {  // no memory in Eigen: a failed step
        return mpc->finish(WAIR_UNKNOWN, plan, predicted, out);
    }
}

int wair_hrom_mpc_resume(wair_hrom_mpc *mpc, int status, const double *w, int iterations, double *plan,
                         double *predicted, wair_hrom_mpc_result *out) {
    if (!mpc || !plan || !predicted || !out || status < 0 || status >= WAIR_STATUS_COUNT) return -1;
    return mpc->resume(status, w, iterations, plan, predicted, out);
}

int wair_hrom_mpc_qp(const wair_hrom_mpc *mpc, wair_hrom_qp_data *out) {
    if (!mpc || !out || !mpc->has_qp_data) return -1;
    *out = {mpc->nv, mpc->n_in, mpc->h.data(), mpc->g.data(), mpc->c_rows.data(), mpc->l_rows.data(),
            mpc->u_rows.data(), mpc->box_lo.data(), mpc->box_hi.data()};
    return 0;
}

}  // extern "C"
