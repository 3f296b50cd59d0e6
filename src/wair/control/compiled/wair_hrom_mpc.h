/* wair_hrom_mpc.h: the MPC step on the full 3D HROM of wair.control.hrom_mpc in C (dense form).
 *
 * A plain C API over wair_hrom_mpc.cpp (Eigen for the small products; the QP is wair_mpc.h's
 * wair_qp, ProxSuite's dense solver with the warm -> cold policy and the certificate). The step is
 * the Python reference's (wair.control.hrom_mpc.HromMpc with engine "python"), operation for
 * operation, and is held equal to it in tests/test_hrom_mpc_compiled.py (u within 1e-9 N, the same
 * statuses and fallbacks):
 *
 *   1. check the data: NaN or inf in x, refs or feet gives WAIR_NOT_FINITE, a chart pitch with
 *      |cos| < cos_pitch_min (the ZYX Euler chart's singularity) WAIR_SINGULAR;
 *   2. per distinct (stance, footholds) of the horizon, linearise the HROM about x and the last
 *      applied input (the generated foothold_linearise, `linearise` below; a non-finite result is
 *      WAIR_NOT_FINITE) and discretise it exactly for inputs held over dt (wair_zoh_series:
 *      F = e^{A dt}, Phi = int_0^dt e^{A s} ds; G = Phi B E, g = Phi c);
 *   3. condense: X = Gamma W + z over the horizon with the inputs held over the input blocks;
 *      an entry of Gamma or z beyond 1e100 (or NaN) is WAIR_OVERFLOW;
 *   4. the terminal weight: the discrete Riccati cost-to-go of the last step's model (wair_dare),
 *      computed at the first step that ends in a stance pair (legs FR, HR, FL, HL) and kept per
 *      pair until reset; the stage weight where the equation has no accepted solution, or with
 *      terminal WAIR_TERMINAL_STAGE;
 *   5. the QP (H = Gamma' Q Gamma + R, g = Gamma' Q (z - refs) + w; the rows of each block's input
 *      constraints and the chart roll and pitch rows of Gamma W; the inputs' box), built at the
 *      first step and updated after, solved by qp_solver: ProxSuite (the first QP's preconditioner
 *      kept) warm-started with a cold retry and certified (wair_qp_solve), a failed solve with
 *      rescue on asking for an exact one (WAIR_NEED_RESCUE: wair_hrom_mpc_qp gives the data,
 *      wair_hrom_mpc_resume takes the answer); or DAQP, exact, warm-started from the last step's
 *      working set with a cold retry (wair_daqp_solve; no rescue: it is the exact method);
 *   6. the solution's inputs W are applied only if they satisfy every input constraint to check_tol
 *      (else WAIR_CONSTRAINT_VIOLATION); a step without a solution falls back to the last plan's
 *      next input while it lasts ("plan"), else holds the last applied input ("hold"). The applied
 *      fan thrusts are moved into their exact cones (the QP's tolerance leaves them by 1e-8 N).
 *
 * Frames and units (SI, rad; as wair.control.hrom_mpc): the state x (12) = [p_B (m, world),
 * Phi_C (chart roll, pitch, yaw, rad; zero in the slope-aligned pose), pdot_B (m/s, world),
 * Phidot_C (rad/s)]; the plant's input u (24) = [lambda (12, N, world: feet FR, HR, FL, HL, zero for
 * swing feet), t_fan (12, N, each fan's own frame, z along its axis)]; footholds (12, m, world, the
 * same order). A step's variables v (18) = [the two stance feet's forces in the slope frame S
 * (x along the slope, y lateral, z normal; slot j is leg stance[j]), the four fans' thrusts (fan
 * frames)]; u = E v with E the slope rotation on each stance foot. Matrices are row-major (C order).
 *
 * Memory and threads: every buffer is allocated by create; a step allocates nothing except the
 * first QP's (after create or reset) and a new stance pair's terminal weight (wair_dare). A handle is one controller's state: calls on one handle must
 * not overlap; handles are independent.
 */
#ifndef WAIR_HROM_MPC_H
#define WAIR_HROM_MPC_H

#include "wair_mpc.h"

#ifdef __cplusplus
extern "C" {
#endif

#define WAIR_HROM_NX 12     /* state */
#define WAIR_HROM_NU 24     /* plant input */
#define WAIR_HROM_NV 18     /* step variables (two stance feet, four fans) */
#define WAIR_HROM_LEGS 4

/* The generated linearisation xdot ~ A x + B u + c about (x, u) on the footholds `feet` with the
 * model parameters `p` (generated/sympy/wair_sympy.h: wair_sympy_foothold_linearise, or
 * wair_casadi_foothold_linearise): A (12 x 12), B (12 x 24), c (12). */
typedef void (*wair_hrom_linearise)(const double *x, const double *u, const double *feet, const double *p,
                                    double *a, double *b, double *c);

enum wair_hrom_terminal { WAIR_TERMINAL_LQR = 0, WAIR_TERMINAL_STAGE = 1 };

/* Every setting of an HROM MPC (wair.control.hrom_mpc_config.HromMpcSettings and what HromMpc
 * derives from it; SI units, rad). Arrays are copied by create. */
typedef struct wair_hrom_mpc_config {
    int horizon;                /* N >= 1 steps of dt */
    double dt;                  /* s, > 0 */
    int n_blocks;               /* input blocks, >= 1 */
    const int *block_lengths;   /* n_blocks steps each >= 1, summing to horizon */
    double r_ws[9];             /* the slope frame S in world coordinates (columns S's axes) */
    double q_stage[144];        /* stage weight of x - x_ref (world coordinates of x), symmetric */
    double r_step[WAIR_HROM_NV]; /* 1/N^2: the diagonal input weight per step variable */
    double w_step[WAIR_HROM_NV]; /* 1/N: the linear input weight per step variable */
    int n_rows;                 /* rows of one step's input constraints rows v <= 0 */
    const double *rows;         /* n_rows x 18 */
    double lo[WAIR_HROM_NV];    /* N: the box of one step's variables, lo <= v <= hi */
    double hi[WAIR_HROM_NV];
    double pitch_min, pitch_max; /* rad: the chart pitch range of every predicted state */
    double roll_bound;          /* rad: |chart roll| of every predicted state (both widened to x) */
    double cos_pitch_min;       /* |cos(pitch)| below it: WAIR_SINGULAR */
    double foot_force_min;      /* N: the normal force of the first "last input" (create, reset) */
    double fan_deflection;      /* rad: each fan's cone half-angle about its axis (>= pi: free, no clip) */
    double fan_t_max;           /* N: each fan's largest thrust */
    double check_tol;           /* N: how far W may violate an input constraint and be applied */
    int terminal;               /* enum wair_hrom_terminal */
    int rescue;                 /* nonzero: a failed ProxSuite solve asks for an exact one (WAIR_NEED_RESCUE) */
    int qp_solver;              /* enum wair_qp_solver: ProxSuite (policy, settings) or DAQP (no rescue) */
    double daqp_primal_tol;     /* DAQP's primal tolerance (N), with WAIR_QP_DAQP */
    wair_hrom_linearise linearise;
    const double *params;       /* the model's parameter vector, n_params doubles */
    int n_params;
    wair_qp_policy policy;      /* the QP's solver policy and ProxSuite settings (wair_qp_create) */
    const char *const *setting_names;
    const double *setting_values;
    int n_settings;
} wair_hrom_mpc_config;

/* The outcome of a step. */
typedef struct wair_hrom_mpc_result {
    double u[WAIR_HROM_NU];     /* the plant input to hold over the next dt (see the frames above) */
    int status;                 /* enum wair_status */
    int fallback;               /* enum wair_fallback */
    int iterations;             /* of every solver pass of the step (and the rescue's) */
} wair_hrom_mpc_result;

/* The QP of the last step that built one: min 1/2 W' H W + g' W s.t. l <= C W <= u, l_box <= W <= u_box
 * (n variables, n_in rows; row-major; valid until the next step). */
typedef struct wair_hrom_qp_data {
    long n, n_in;
    const double *h, *g, *c, *l, *u, *l_box, *u_box;
} wair_hrom_qp_data;

typedef struct wair_hrom_mpc wair_hrom_mpc;

/* A new controller, or NULL if `config` is invalid (a size out of range, blocks not summing to the
 * horizon, a NaN, no linearise) or memory ran out. */
wair_hrom_mpc *wair_hrom_mpc_create(const wair_hrom_mpc_config *config);
void wair_hrom_mpc_free(wair_hrom_mpc *mpc);

/* Forget the warm start (the next QP is built anew), the terminal weights, the last plan; the last
 * input becomes the stance feet's foot_force_min along S-z, no thrust. */
void wair_hrom_mpc_reset(wair_hrom_mpc *mpc);

/* The stabilising solution `p` (n x n) of the discrete algebraic Riccati equation
 *     P = Q + F' P F - F' P G (R + G' P G)^-1 G' P F,   R = diag(r_diag),
 * for F (n x n), G (n x m), Q (n x n, symmetric positive semi-definite), r_diag (m, > 0), by the
 * structure-preserving doubling algorithm (wair_dare.cpp); `doublings` (NULL: not wanted) its
 * iterations. 0 on success; -1 (p untouched) on a bad argument, a non-finite iterate, no convergence
 * in 100 doublings or a residual beyond 1e-9 of |Q| + |F' P F| (Frobenius norms). Allocates. */
int wair_dare(int n, int m, const double *f, const double *g, const double *q, const double *r_diag,
              double *p, int *doublings);

/* One step from the state `x` (12) to the references `refs` (N x 12, the states at steps 1..N)
 * with the stance pair stances[2k], stances[2k + 1] (legs 0..3) on the footholds feet[12 k ..]
 * (N x 12, m, world) at step k. Writes the plan (N x 18: each step's variables, NaN without a
 * solution), the predicted states (N x 12, NaN likewise) and the outcome, and returns out->status.
 * One status is a request that leaves the step unfinished (nothing applied): WAIR_NEED_RESCUE (solve
 * wair_hrom_mpc_qp's QP exactly and call wair_hrom_mpc_resume; a step instead drops the unfinished
 * one). -1 on a NULL argument or a leg out of range. */
int wair_hrom_mpc_step(wair_hrom_mpc *mpc, const double *x, const double *refs, const int *stances,
                       const double *feet, double *plan, double *predicted, wair_hrom_mpc_result *out);

/* Finish a step that returned WAIR_NEED_RESCUE with the exact solve's `status` (enum wair_status:
 * WAIR_SOLVED, or the failure's), its solution `w` (n doubles of wair_hrom_mpc_qp; NULL if none) and
 * its `iterations`; the next solve starts cold. Returns out->status; -1 if no step awaits a rescue. */
int wair_hrom_mpc_resume(wair_hrom_mpc *mpc, int status, const double *w, int iterations, double *plan,
                         double *predicted, wair_hrom_mpc_result *out);

/* The QP of the last step that built one; 0, or -1 before the first. */
int wair_hrom_mpc_qp(const wair_hrom_mpc *mpc, wair_hrom_qp_data *out);

#ifdef __cplusplus
}
#endif

#endif /* WAIR_HROM_MPC_H */
