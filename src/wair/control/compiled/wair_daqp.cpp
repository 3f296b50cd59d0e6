/* wair_daqp.cpp: wair_mpc.h's wair_daqp, a dense QP solved by DAQP (third_party/daqp, version
 * 0.11.0: the dual active-set method of the Python `daqp` that wair.control.qp.solve_exact calls),
 * kept as one workspace so that a solve is warm-started from the working set the previous one
 * ended with, and only what changed is formed again:
 *
 *   H   the Cholesky factor R and its inverse, and M = C R^-1 (DAQP_UPDATE_Rinv);
 *   C   M (DAQP_UPDATE_M);   g   v = R^-T g (DAQP_UPDATE_v);   bounds   d (DAQP_UPDATE_d).
 *
 * The data are DAQP's as wair.control.qp._daqp_rows lays them out: the box bounds first, then the
 * rows, bounds beyond DAQP's infinity (1e30) clipped to it, every constraint an inequality. The
 * policy: a warm solve, and if it does not end optimal a cold one (the working set emptied); the
 * exit flags are mapped as wair.control.qp._DAQP (1, 2 solved; -1 primal_infeasible, -2 cycling,
 * -3 dual_infeasible, -4 max_iter, -5 nonconvex; any other unknown).
 */
#include <algorithm>
#include <cstring>
#include <vector>

#include "wair_mpc.h"

extern "C" {
#include "api.h"
#include "utils.h"  // daqp_update_ldp
}

namespace {

int status_of(int flag) {
    switch (flag) {
        case DAQP_EXIT_OPTIMAL:
        case DAQP_EXIT_SOFT_OPTIMAL: return WAIR_SOLVED;
        case DAQP_EXIT_INFEASIBLE: return WAIR_PRIMAL_INFEASIBLE;
        case DAQP_EXIT_CYCLE: return WAIR_CYCLING;
        case DAQP_EXIT_UNBOUNDED: return WAIR_DUAL_INFEASIBLE;
        case DAQP_EXIT_ITERLIMIT: return WAIR_MAX_ITER;
        case DAQP_EXIT_NONCONVEX: return WAIR_NONCONVEX;
        default: return WAIR_UNKNOWN;
    }
}

double clipped(double v) { return std::min(std::max(v, -DAQP_INF), DAQP_INF); }

}  // namespace

struct wair_daqp {
    wair_daqp(int n_, int n_in_, double primal_tol)
        : n(n_), m(n_ + n_in_), h(n_ * n_), g(n_), c(static_cast<size_t>(n_in_) * n_), upper(m), lower(m),
          sense(m, 0), x(n_), lam(m) {
        daqp_default_settings(&settings);
        settings.primal_tol = primal_tol;
        problem.n = n;
        problem.m = m;
        problem.ms = n;
        problem.H = h.data();
        problem.f = g.data();
        problem.A = c.data();
        problem.bupper = upper.data();
        problem.blower = lower.data();
        problem.sense = sense.data();
        result.x = x.data();
        result.lam = lam.data();
    }

    ~wair_daqp() { release(); }

    void release() {
        if (!set_up) return;
        work.settings = nullptr;  // ours, not the workspace's to free
        free_daqp_workspace(&work);
        free_daqp_ldp(&work);
        work = DAQPWorkspace{};
        set_up = false;
    }

    int solve(const double *h_in, const double *g_in, const double *c_in, const double *l, const double *u,
              const double *l_box, const double *u_box) {
        const int mask = (h_in ? DAQP_UPDATE_Rinv : 0) | (g_in ? DAQP_UPDATE_v : 0) | (c_in ? DAQP_UPDATE_M : 0) |
                         (l || u || l_box || u_box ? DAQP_UPDATE_d : 0);
        if (h_in) std::memcpy(h.data(), h_in, sizeof(double) * h.size());
        if (g_in) std::memcpy(g.data(), g_in, sizeof(double) * n);
        if (c_in) std::memcpy(c.data(), c_in, sizeof(double) * c.size());
        for (int i = 0; l_box && i < n; i++) lower[i] = clipped(l_box[i]);
        for (int i = 0; u_box && i < n; i++) upper[i] = clipped(u_box[i]);
        for (int i = n; l && i < m; i++) lower[i] = clipped(l[i - n]);
        for (int i = n; u && i < m; i++) upper[i] = clipped(u[i - n]);
        iterations = 0;
        int flag;
        if (!set_up) {
            work.settings = &settings;
            flag = setup_daqp(&problem, &work, nullptr);
            set_up = flag >= 0;
            if (!set_up) {
                work = DAQPWorkspace{};
                warm = false;
                return status_of(flag);
            }
        } else if ((flag = daqp_update_ldp(mask, &work, &problem)) < 0) {
            forget();
            return status_of(flag);
        }
        daqp_solve(&result, &work);
        iterations = result.iter;
        if (status_of(result.exitflag) == WAIR_SOLVED || !warm) return finish();
        daqp_deactivate_constraints(&work);  // cold: from the empty working set
        daqp_solve(&result, &work);
        iterations += result.iter;
        return finish();
    }

    int finish() {
        int status = status_of(result.exitflag);
        warm = status == WAIR_SOLVED;
        if (!warm) forget();
        return status;
    }

    void forget() {
        if (set_up) daqp_deactivate_constraints(&work);
        warm = false;
    }

    int n, m;
    std::vector<double> h, g, c, upper, lower;
    std::vector<int> sense;
    std::vector<double> x, lam;
    DAQPSettings settings{};
    DAQPProblem problem{};
    DAQPWorkspace work{};
    DAQPResult result{};
    bool set_up = false, warm = false;
    int iterations = 0;
};

extern "C" {

wair_daqp *wair_daqp_create(long n, long n_in, double primal_tol) {
    if (n < 1 || n_in < 0 || n + n_in > 1000000 || !(primal_tol > 0)) return nullptr;
    try {
        return new wair_daqp(static_cast<int>(n), static_cast<int>(n_in), primal_tol);
    } catch (...) {
        return nullptr;
    }
}

void wair_daqp_free(wair_daqp *qp) { delete qp; }

int wair_daqp_solve(wair_daqp *qp, const double *h, const double *g, const double *c, const double *l,
                    const double *u, const double *l_box, const double *u_box) {
    if (!qp) return WAIR_UNKNOWN;
    if (!qp->set_up && !(h && g && (qp->m == qp->n || (c && l && u)) && l_box && u_box)) return WAIR_UNKNOWN;
    return qp->solve(h, g, c, l, u, l_box, u_box);
}

void wair_daqp_forget(wair_daqp *qp) {
    if (qp) qp->forget();
}

const double *wair_daqp_x(const wair_daqp *qp) { return qp ? qp->x.data() : nullptr; }

int wair_daqp_iterations(const wair_daqp *qp) { return qp ? qp->iterations : 0; }

}  // extern "C"
