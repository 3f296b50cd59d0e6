/* vlip_loop.c: the closed-loop VLIP climb in C (vlip_loop.h). */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include "vlip_loop.h"

#include <math.h>
#include <time.h>

double wair_cop_rule(double x_com, double x_cop, double stride) {
    double half = 0.5 * stride;
    double ahead = x_com - x_cop;
    if (ahead > half) {
        x_cop += ceil((ahead - half) / stride) * stride;
        if (x_com - x_cop > half) x_cop += stride;
        return x_cop;
    }
    double behind_max = half * (1 + 1e-9) + 1e-12;
    double behind = x_cop - x_com;
    if (behind > behind_max) {
        x_cop -= ceil((behind - behind_max) / stride) * stride;
        if (x_cop - x_com > behind_max) x_cop -= stride;
    }
    return x_cop;
}

void wair_vlip_loop_start(wair_vlip_loop *loop, double x0, double xdot0) {
    loop->k = 0;
    loop->x[0] = x0;
    loop->x[1] = xdot0;
    loop->x_cop = x0 + 0.5 * loop->stride;
    loop->pending = 0;
    loop->stop = WAIR_STOP_NONE;
    loop->stop_time = NAN;
}

static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1e9 * (double)t.tv_sec + (double)t.tv_nsec;
}

/* Whether the state is out of the bounded region about the reference `ref` (Scenario.diverged). */
static int diverged(const wair_vlip_loop *loop, const double *ref) {
    double x = loop->x[0], xdot = loop->x[1];
    if (!(isfinite(x) && isfinite(xdot))) return 1;
    return fabs(x - ref[0]) > loop->divergence_bound || fabs(xdot - ref[1]) > loop->speed_error_max;
}

/* Row k of the log, the stop check and the plant, after step k's MPC step. */
static int finish(wair_vlip_loop *loop) {
    long k = loop->k;
    const double *ref = loop->ref + 2 * k, *u = loop->res.u0;
    double x_cop = loop->x_cop, force[2], xddot, next[2];
    const double *thrust_in[5] = {loop->x, u, &x_cop, &loop->slope, loop->p};
    const double *accel_in[4] = {loop->x, u, &x_cop, loop->p};
    double *thrust_out[1] = {force}, *accel_out[1] = {&xddot};
    loop->thrust(thrust_in, thrust_out);
    loop->accel(accel_in, accel_out);
    double *row = loop->num + (long)WAIR_VLIP_LOG_COLUMNS * k;
    double values[WAIR_VLIP_LOG_COLUMNS] = {(double)k * loop->dt, loop->x[0], loop->x[1], ref[0], ref[1],
                                            x_cop, u[0], u[1], force[0], force[1], xddot};
    for (int j = 0; j < WAIR_VLIP_LOG_COLUMNS; j++) row[j] = values[j];
    loop->solve_us[k] = 1e-3 * loop->step_ns;
    loop->iterations[k] = loop->res.iterations;
    loop->relinearised[k] = loop->res.relinearised;
    loop->status[k] = loop->res.status;
    loop->fallback[k] = loop->res.fallback;
    loop->k = k + 1;
    if (loop->diverged) {
        loop->stop = WAIR_STOP_DIVERGED;
        loop->stop_time = (double)k * loop->dt;
        return WAIR_LOOP_STOP;
    }
    const double *plant_in[6] = {loop->x, u, &x_cop, &loop->h, &loop->substeps, loop->p};
    double *plant_out[1] = {next};
    if (loop->rk4(plant_in, plant_out) != 0 || !(isfinite(next[0]) && isfinite(next[1]))) {
        loop->stop = WAIR_STOP_NOT_FINITE;
        loop->stop_time = (double)(k + 1) * loop->dt;
        return WAIR_LOOP_STOP;
    }
    loop->x[0] = next[0];
    loop->x[1] = next[1];
    return WAIR_LOOP_PAUSED;
}

int wair_vlip_loop_run(wair_vlip_loop *loop, long until) {
    if (loop->stop != WAIR_STOP_NONE) return WAIR_LOOP_STOP;
    if (until > loop->steps) until = loop->steps;
    while (loop->k < until) {
        const double *ref = loop->ref + 2 * loop->k;
        if (!loop->pending) {
            loop->x_cop = wair_cop_rule(loop->x[0], loop->x_cop, loop->stride);
            loop->diverged = diverged(loop, ref);
            loop->step_ns = 0.0;
        }
        double t0 = now_ns();
        int status = loop->api->step(loop->mpc, loop->x, ref + 2, loop->x_cop, loop->plan, &loop->res);
        loop->step_ns += now_ns() - t0;
        loop->pending = status == WAIR_NEED_MODEL || status == WAIR_NEED_RESCUE;
        if (loop->pending) return status == WAIR_NEED_MODEL ? WAIR_LOOP_NEED_MODEL : WAIR_LOOP_NEED_RESCUE;
        int outcome = finish(loop);
        if (outcome != WAIR_LOOP_PAUSED) return outcome;
    }
    return loop->k >= loop->steps ? WAIR_LOOP_END : WAIR_LOOP_PAUSED;
}

int wair_vlip_loop_resume(wair_vlip_loop *loop, int status, const double *u, int iterations) {
    if (!loop->pending) return -1;
    double t0 = now_ns();
    if (loop->api->resume(loop->mpc, status, u, iterations, loop->plan, &loop->res) < 0) return -1;
    loop->step_ns += now_ns() - t0;
    loop->pending = 0;
    int outcome = finish(loop);
    if (outcome == WAIR_LOOP_PAUSED && loop->k >= loop->steps) return WAIR_LOOP_END;
    return outcome;
}
