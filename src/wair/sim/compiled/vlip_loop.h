/* vlip_loop.h: the closed-loop VLIP climb of wair.sim.vlip, step for step, in C.
 *
 * The loop of wair.sim.vlip's reference (`engine="python"`), operation for operation: per MPC step
 * k, the COP rule, the divergence check, the MPC step (wair_mpc.h, reached through wair_mpc_api),
 * eq. 10's thrust and eq. 12's acceleration for the log, then the plant over the step (the generated
 * vlip_com_accel_rk4: all the RK4 substeps of the step, the force and the COP held). The generated
 * functions are the kernels' own (capsules "wair.kernel"), called with the registry's calling
 * convention; the tests hold the log equal to the reference loop's bit for bit.
 *
 * The loop pauses where Python has work to do: at `until` (a progress report), and when the MPC
 * step asks for a model (WAIR_LOOP_NEED_MODEL: give it to the step, run again: the step is redone
 * with the same data) or for an exact solve (WAIR_LOOP_NEED_RESCUE: finish the step by
 * wair_vlip_loop_resume).
 *
 * Frames and units: slope frame, x along the slope (m, up); state [x_com, xdot_com] (m, m/s);
 * forces [lambda_x, lambda_y] (N); thrust [F_x, F_y] (N, slope frame); times in s.
 */
#ifndef WAIR_VLIP_LOOP_H
#define WAIR_VLIP_LOOP_H

#include <stdint.h>

#include "wair_mpc.h"

/* The most MPC steps of a run (a run's log: about 100 bytes a step). */
#define WAIR_LOOP_STEPS_MAX 100000000L

/* A generated function, as the registry calls it (generated/wair_registry.h): 0, or k >= 1 if an
 * RK4 stage state of step k is not finite. */
typedef int (*wair_kernel)(const double **in, double **out);

/* What wair_vlip_loop_run and wair_vlip_loop_resume return. */
enum wair_loop_outcome {
    WAIR_LOOP_PAUSED = 0,  /* `until` reached */
    WAIR_LOOP_END,         /* every step done */
    WAIR_LOOP_STOP,        /* the run stopped: see `stop` */
    WAIR_LOOP_NEED_MODEL,  /* the MPC step asked for a model (wair_mpc_step's WAIR_NEED_MODEL) */
    WAIR_LOOP_NEED_RESCUE  /* the MPC step asked for an exact solve (WAIR_NEED_RESCUE) */
};

/* Why a run stopped. */
enum wair_loop_stop {
    WAIR_STOP_NONE = 0,
    WAIR_STOP_DIVERGED,    /* the state left the bounded region about the reference (row k logged) */
    WAIR_STOP_NOT_FINITE   /* the plant's state is not finite after step k (row k logged) */
};

/* The columns of a log row: t, x, xdot, x_ref, xdot_ref, x_cop, lambda_x, lambda_y, F_x, F_y, xddot
 * (wair.sim.schema.LOG_COLUMNS[:11]). */
#define WAIR_VLIP_LOG_COLUMNS 11

typedef struct wair_vlip_loop {
    /* The run, set by the caller and not changed by the loop. */
    const wair_mpc_api *api;
    wair_mpc *mpc;
    wair_kernel accel;   /* vlip_com_accel(x, u, x_cop, p) -> xddot (eq. 12) */
    wair_kernel thrust;  /* vlip_thrust(x, u, x_cop, slope, p) -> [F_x, F_y] (eq. 10) */
    wair_kernel rk4;     /* vlip_com_accel_rk4(x, u, x_cop, h, n, p) -> x after n RK4 steps of h */
    const double *p;     /* the robot's parameter vector (wair.Vlip.parameter_vector) */
    long steps;          /* MPC steps */
    int horizon;         /* the MPC's horizon N */
    double dt;           /* s, the MPC step */
    double h, substeps;  /* s, the plant's RK4 step, and its count per MPC step */
    double slope;        /* rad */
    double stride;       /* m, the COP rule's stride */
    double divergence_bound;  /* m, |x - x_ref| beyond it stops the run */
    double speed_error_max;   /* m/s, |xdot - xdot_ref| beyond it stops the run */
    const double *ref;   /* (steps + horizon) x 2 reference states at k dt, row-major */
    /* The log, `steps` rows each, owned by the caller. */
    double *num;         /* steps x WAIR_VLIP_LOG_COLUMNS */
    double *solve_us;    /* us, the MPC step's time in C (the time Python takes to answer a request left out) */
    int64_t *iterations, *relinearised;
    int *status, *fallback; /* enum wair_status, enum wair_fallback */
    double *plan;        /* scratch: 2 horizon doubles */
    /* The state: step k is next; [x, xdot] the plant's; x_cop the COP. */
    long k;
    double x[2], x_cop;
    int pending;         /* step k's MPC step awaits an answer */
    int stop;            /* enum wair_loop_stop */
    double stop_time;    /* s, when the run stopped */
    double step_ns;      /* the pending step's time so far */
    int diverged;        /* step k's state is out of the bounded region */
    wair_mpc_result res;
} wair_vlip_loop;

/* The COP (m) after the rule for the COM at `x_com` (wair.sim.scenario.cop_rule, the same arithmetic). */
double wair_cop_rule(double x_com, double x_cop, double stride);

/* Start at step 0 from [x0, xdot0], the COP half a stride ahead (wair.sim.vlip). */
void wair_vlip_loop_start(wair_vlip_loop *loop, double x0, double xdot0);

/* Run the steps from loop->k up to `until` (at most steps): see enum wair_loop_outcome. */
int wair_vlip_loop_run(wair_vlip_loop *loop, long until);

/* Finish step k that asked for an exact solve with its outcome (wair_mpc_resume's arguments), then
 * stop there (WAIR_LOOP_PAUSED, or WAIR_LOOP_STOP); -1 if no step awaits one. */
int wair_vlip_loop_resume(wair_vlip_loop *loop, int status, const double *u, int iterations);

#endif /* WAIR_VLIP_LOOP_H */
