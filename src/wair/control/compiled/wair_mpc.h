/* wair_mpc.h: the VLIP MPC step of wair.control.mpc in C (ProxSuite's dense solver, compiled).
 *
 * A plain C API over one C++ translation unit (wair_mpc.cpp) that holds ProxSuite: link it from C
 * or C++, nothing else is needed at run time. The step is the Python reference's
 * (wair.control.mpc.Mpc with engine="python"), operation for operation, and is held equal to it in
 * the tests (u_0 within 1e-9 N, the same statuses and fallbacks):
 *
 *   1. load w = [x_0, Z_ref (flattened), x_cop, 1] and check it: non-finite data give
 *      WAIR_NOT_FINITE, contradicting normal-force bounds WAIR_INFEASIBLE_BOUNDS, data whose QP
 *      would overflow float64 (|M| |w| beyond 1e300) WAIR_OVERFLOW; none of them calls the solver;
 *   2. re-linearise when the rule says so (wair.control.mpc's docstring): switch to the model of
 *      the grid point nearest the last applied lambda_y (linearise_about = WAIR_ABOUT_COP) or about
 *      the current state (WAIR_ABOUT_STATE); a model not given yet is asked for (WAIR_NEED_MODEL);
 *   3. g = M w, update the QP (the Hessian only after re-linearising), solve it warm-started with
 *      a cold retry, and certify ProxSuite's answer by the duality gap of its multipliers
 *      (wair.control.qp: warm -> cold, the certificate); or, with qp_solver WAIR_QP_DAQP, solve it
 *      exactly by DAQP warm-started from the last step's working set (wair_daqp; no rescue);
 *   4. accept u_0 if it is admissible (bounds and friction cone to check_tol), else, with
 *      rescue on, ask the caller for an exact solve of the same QP (WAIR_NEED_RESCUE: in Python,
 *      DAQP); else fall back: the next input of the last plan while it lasts, else the last
 *      applied force, projected onto the bounds and the cone.
 *
 * Frames and units (as wair.control.mpc): slope frame, x along the slope (m, up); state
 * [x_com, xdot_com] (m, m/s); forces u = [lambda_x, lambda_y] (N). The QP's variable is
 * U = [u_0, ..., u_{N-1}] (nu = 2 N entries); its data per model (wair.control.condensing): the
 * Hessian `hess` (nu x nu) and the map `m` (nu x (nu + 4)) with g = m w. Matrices are row-major
 * (C order). Every function takes and returns plain doubles and ints; no allocation in a step
 * except the first QP's (after create or reset) and a model's (set_model).
 *
 * Threads: a handle is one controller's state; calls on one handle must not overlap. Handles are
 * independent of one another.
 */
#ifndef WAIR_MPC_H
#define WAIR_MPC_H

#ifdef __cplusplus
extern "C" {
#endif

/* Statuses of a step, the names of wair.control.qp.STATUSES and of the MPCs' failures
 * (wair_status_name gives the name). WAIR_NEED_MODEL and WAIR_NEED_RESCUE are requests: the step
 * is not finished, see wair_mpc_step and wair_hrom_mpc_step. */
enum wair_status {
    WAIR_SOLVED = 0,
    WAIR_MAX_ITER,
    WAIR_PRIMAL_INFEASIBLE,
    WAIR_DUAL_INFEASIBLE,
    WAIR_CLOSEST_PRIMAL_FEASIBLE,
    WAIR_NOT_RUN,
    WAIR_UNCERTIFIED,           /* ProxSuite said solved, its multipliers do not certify it */
    WAIR_UNKNOWN,
    WAIR_NOT_FINITE,            /* NaN or inf in the data, or a non-finite solution */
    WAIR_OVERFLOW,              /* the QP's data would overflow float64 */
    WAIR_INFEASIBLE_BOUNDS,     /* lambda_min > lambda_y_max: no admissible force */
    WAIR_CONSTRAINT_VIOLATION,  /* a solved u_0 outside the bounds or the cone by more than check_tol */
    WAIR_UNSOLVED,              /* the exact rescue failed too */
    WAIR_NEED_MODEL,            /* request: give the model asked for (wair_mpc_set_model), step again */
    WAIR_NEED_RESCUE,           /* request: solve the QP exactly, pass the result to wair_mpc_resume */
    WAIR_SINGULAR,              /* the HROM's chart pitch at its Euler singularity (wair_hrom_mpc.h) */
    WAIR_CYCLING,               /* the exact rescue (DAQP) cycled */
    WAIR_NONCONVEX,             /* the exact rescue found the QP non-convex */
    WAIR_STATUS_COUNT
};

/* What was applied when the QP's u_0 was not (wair_fallback_name gives the name). */
enum wair_fallback {
    WAIR_FALLBACK_NONE = 0,     /* "": ProxSuite's u_0 */
    WAIR_FALLBACK_ACTIVE_SET,   /* "active_set": the exact rescue's u_0 */
    WAIR_FALLBACK_PLAN,         /* "plan": the next input of the last successful plan */
    WAIR_FALLBACK_HOLD,         /* "hold": the last applied force */
    WAIR_FALLBACK_COUNT
};

enum wair_linearise_about { WAIR_ABOUT_COP = 0, WAIR_ABOUT_STATE = 1 };

/* ProxSuite's initial guess of a cold solve (wair.control.qp.QpSettings.cold_guess). */
enum wair_cold_guess { WAIR_COLD_NONE = 0, WAIR_COLD_EQUALITY_CONSTRAINED = 1 };

/* The solver policy of wair.control.qp.ProxQp: warm-started solve, cold retry with the proximal
 * parameters reset, the certificate. ProxSuite's own settings are set by name
 * (wair_mpc_set_setting). */
typedef struct wair_qp_policy {
    int cold_guess;          /* enum wair_cold_guess */
    long max_iter;           /* ProxSuite's max_iter of a cold solve (and of a warm one without warm_max_iter) */
    long warm_max_iter;      /* max_iter of a warm solve; <= 0: max_iter */
    double certificate_tol;  /* multiplier sign tolerance of the certificate (the QP's eps_abs, its row units) */
} wair_qp_policy;

/* The QP solver of a compiled step: ProxSuite (wair_qp, the default) or DAQP (wair_daqp). */
enum wair_qp_solver { WAIR_QP_PROXSUITE = 0, WAIR_QP_DAQP = 1 };

/* Every setting of an MPC (wair.control.mpc_config.MpcConfig; SI units). */
typedef struct wair_mpc_config {
    int horizon;                /* N >= 1 steps */
    double mu;                  /* friction coefficient: |lambda_x| <= mu lambda_y, > 0 */
    double lambda_min;          /* N, lambda_y >= lambda_min */
    double lambda_x_max;        /* N, |lambda_x| <= lambda_x_max */
    double lambda_y_max;        /* N, lambda_y <= lambda_y_max (< lambda_min: every step infeasible_bounds) */
    double check_tol;           /* N, how far u_0 may violate a bound or the cone and be applied */
    int linearise_about;        /* enum wair_linearise_about */
    double relinearise_dlambda; /* N, drift of the applied lambda_y that re-linearises (+ 1e-9 N; inf: never) */
    double relinearise_dx;      /* m, drift of x_com - x_cop that re-linearises (WAIR_ABOUT_STATE; inf: never) */
    double lambda_grid;         /* N, spacing of the grid of normal forces (WAIR_ABOUT_COP), > 0 */
    int rescue;                 /* nonzero: a failed ProxSuite solve asks for an exact one (WAIR_NEED_RESCUE) */
    wair_qp_policy policy;
    int qp_solver;              /* enum wair_qp_solver: ProxSuite (policy, settings) or DAQP (no rescue) */
    double daqp_primal_tol;     /* N, DAQP's primal tolerance, with WAIR_QP_DAQP */
} wair_mpc_config;

/* The outcome of a step. */
typedef struct wair_mpc_result {
    double u0[2];        /* N, [lambda_x, lambda_y]: the force to apply over the next step */
    int status;          /* enum wair_status */
    int fallback;        /* enum wair_fallback */
    int iterations;      /* ProxSuite's iterations of every pass of the step (and the rescue's) */
    int relinearised;    /* 1 if the model (and the Hessian) was switched or found to overflow */
    long model_key;      /* the key of the model in use (-1: none yet); with WAIR_NEED_MODEL the key to give */
    double model_xi;     /* with WAIR_NEED_MODEL: the point asked for, x_com - x_cop (m, COP frame) */
    double model_lambda_y; /* with WAIR_NEED_MODEL: the point's lambda_y (N) */
} wair_mpc_result;

typedef struct wair_mpc wair_mpc;

/* A new controller, or NULL if `config` is invalid (horizon < 1, a non-positive mu, check_tol,
 * lambda_grid, a negative bound, a NaN) or memory ran out. */
wair_mpc *wair_mpc_create(const wair_mpc_config *config);
void wair_mpc_free(wair_mpc *mpc);

/* 1 if `name` is a ProxSuite setting that wair_mpc_set_setting takes and `value` fits it, else 0. */
int wair_qp_setting_valid(const char *name, double value);

/* Set ProxSuite setting `name` (a field of proxsuite::proxqp::Settings, e.g. "eps_abs",
 * "default_rho", "max_iter_in", "check_duality_gap"; bools and enums as numbers) for the QPs
 * built from now on (at the first step after create or reset). Settings are applied in the
 * order given, to ProxSuite's defaults. 0 on success, -1 for an unknown name, "initial_guess"
 * (the policy's) or a value the field cannot hold. */
int wair_mpc_set_setting(wair_mpc *mpc, const char *name, double value);

/* Give the model linearised about (xi m, lambda_y N) (wair.control.condensing.Model): `hess`
 * (nu x nu) and `m` (nu x (nu + 4)), row-major, copied. WAIR_ABOUT_COP: the grid point `key` =
 * round(lambda_y / lambda_grid) (ties to even), xi = 0, kept for the life of the handle (give
 * them all ahead, or when asked). WAIR_ABOUT_STATE: the model asked for by the last
 * WAIR_NEED_MODEL, `key` any number naming it. A model with a non-finite entry is kept: a switch
 * to it gives WAIR_OVERFLOW. 0 on success, -1 on a bad argument or no memory. */
int wair_mpc_set_model(wair_mpc *mpc, long key, double xi, double lambda_y, const double *hess,
                       const double *m);

/* Forget the warm start, the linearisation point, the last plan; the last applied force becomes
 * `last_force` (N; NULL: [0, lambda_min]). The models given stay. */
void wair_mpc_reset(wair_mpc *mpc, const double *last_force);

/* One MPC step from the state `x0` ([x_com m, xdot_com m/s]) toward the references `x_ref`
 * (N states [x_com, xdot_com], 2 N doubles) about the COP `x_cop` (m). Writes the plan U
 * (2 N doubles, N; NaN when the step has no solution) to `plan` and the outcome to `out`, and
 * returns out->status. Two statuses are requests and leave the step unfinished (no force, no
 * plan): WAIR_NEED_MODEL (give the model of out->model_key, out->model_xi, out->model_lambda_y
 * by wair_mpc_set_model and call wair_mpc_step again with the same data) and WAIR_NEED_RESCUE
 * (solve the QP of wair_mpc_linear_term and the model in use exactly and call wair_mpc_resume; a
 * step instead drops the unfinished one). */
int wair_mpc_step(wair_mpc *mpc, const double *x0, const double *x_ref, double x_cop, double *plan,
                  wair_mpc_result *out);

/* Finish a step that returned WAIR_NEED_RESCUE with the exact solve's `status` (WAIR_SOLVED,
 * WAIR_UNSOLVED or WAIR_OVERFLOW), its solution `u` (2 N doubles; NULL if none) and its
 * `iterations`. Returns out->status; -1 (and nothing done) if no step awaits a rescue. */
int wair_mpc_resume(wair_mpc *mpc, int status, const double *u, int iterations, double *plan,
                    wair_mpc_result *out);

/* The linear term g (2 N doubles) of the last QP, NULL before the first; valid until the next step. */
const double *wair_mpc_linear_term(const wair_mpc *mpc);

/* The horizon N the controller was created with (0 for NULL). */
int wair_mpc_horizon(const wair_mpc *mpc);

/* A dense QP of n variables, n_eq equalities, n_in inequality rows and (box nonzero) n box bounds,
 *     min 1/2 x' H x + g' x   s.t.  A x = b,  l <= C x <= u,  l_box <= x <= u_box,
 * solved by ProxSuite with `policy` (warm -> cold, the certificate: wair.control.qp.ProxQp and
 * CompiledQp) and ProxSuite's settings `names[i]` = `values[i]` (count of them; see
 * wair_mpc_set_setting). For QPs whose data change every step (the HROM MPC's). NULL on a bad
 * argument or no memory. */
typedef struct wair_qp wair_qp;
wair_qp *wair_qp_create(long n, long n_eq, long n_in, int box, const wair_qp_policy *policy,
                        const char *const *names, const double *values, int count);
void wair_qp_free(wair_qp *qp);

/* The whole QP (row-major matrices; NULL: absent, l_box and u_box only with box); the next solve
 * is cold. 0 on success, -1 on an exception in ProxSuite (bad data). */
int wair_qp_init(wair_qp *qp, const double *h, const double *g, const double *a, const double *b,
                 const double *c, const double *l, const double *u, const double *l_box,
                 const double *u_box);

/* The parts that changed (NULL: unchanged); update_preconditioner nonzero re-equilibrates the QP
 * (ProxSuite's update option; zero keeps the first QP's scaling). 0 on success, -1 as init. */
int wair_qp_update(wair_qp *qp, const double *h, const double *g, const double *a, const double *b,
                   const double *c, const double *l, const double *u, const double *l_box,
                   const double *u_box, int update_preconditioner);

/* Solve warm, then cold: WAIR_SOLVED (certified) or the last pass's status. */
int wair_qp_solve(wair_qp *qp);
/* Start the next solve cold (the caller rejected this solution). */
void wair_qp_forget(wair_qp *qp);
/* The solution (n doubles; its storage lives as long as the QP) and the iterations of the last solve. */
const double *wair_qp_x(const wair_qp *qp);
int wair_qp_iterations(const wair_qp *qp);

/* The dense QP of n variables, n_in rows and n box bounds (no equalities),
 *     min 1/2 x' H x + g' x   s.t.  l <= C x <= u,  l_box <= x <= u_box,
 * solved by DAQP (third_party/daqp; wair_daqp.cpp), exactly to rounding: `primal_tol` its primal
 * feasibility tolerance (the rows' units; wair.control.qp.solve_exact's eps). One workspace: a
 * solve starts from the working set the last optimal one ended with (warm), else from the empty
 * set (cold; the first, and the one after a failure or wair_daqp_forget), and a warm solve that
 * does not end optimal is retried cold. NULL on a bad argument or no memory. */
typedef struct wair_daqp wair_daqp;
wair_daqp *wair_daqp_create(long n, long n_in, double primal_tol);
void wair_daqp_free(wair_daqp *qp);

/* Solve with the parts that changed since the last solve (NULL: unchanged; all of them at the first,
 * C, l, u only with n_in > 0; row-major, copied): WAIR_SOLVED or the failure's status
 * (WAIR_PRIMAL_INFEASIBLE, WAIR_DUAL_INFEASIBLE, WAIR_CYCLING, WAIR_MAX_ITER, WAIR_NONCONVEX,
 * WAIR_UNKNOWN: wair.control.qp's names of DAQP's exit flags). */
int wair_daqp_solve(wair_daqp *qp, const double *h, const double *g, const double *c, const double *l,
                    const double *u, const double *l_box, const double *u_box);
/* Start the next solve cold. */
void wair_daqp_forget(wair_daqp *qp);
/* The last solve's x (n doubles, living as long as the QP) and its iterations (both passes). */
const double *wair_daqp_x(const wair_daqp *qp);
int wair_daqp_iterations(const wair_daqp *qp);

/* The name of a status or fallback, as wair.control (e.g. "solved", "max_iter", "plan"); "?" if unknown. */
const char *wair_status_name(int status);
const char *wair_fallback_name(int fallback);

/* The step's functions for compiled code of another Python extension module, which cannot link
 * this one's: wair.control._mpc holds one of these in the capsule "wair.control._mpc.API"
 * (PyCapsule_Import), and VlipStep.handle() gives a step's wair_mpc as a capsule "wair.mpc" that keeps
 * its VlipStep alive. The closed loop of wair.sim._loop steps the MPC through it. */
typedef struct wair_mpc_api {
    int (*step)(wair_mpc *mpc, const double *x0, const double *x_ref, double x_cop, double *plan,
                wair_mpc_result *out);
    int (*resume)(wair_mpc *mpc, int status, const double *u, int iterations, double *plan,
                  wair_mpc_result *out);
    const double *(*linear_term)(const wair_mpc *mpc);
    int (*horizon)(const wair_mpc *mpc);
    const char *(*status_name)(int status);
    const char *(*fallback_name)(int fallback);
} wair_mpc_api;

#ifdef __cplusplus
}
#endif

#endif /* WAIR_MPC_H */
