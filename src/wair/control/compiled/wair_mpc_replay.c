/* wair_mpc_replay: replays a recorded MPC sequence through the C API of wair_mpc.h and times each
 * step with clock_gettime. Plain C99 (POSIX clock): it includes nothing of wair but wair_mpc.h,
 * as a robot's controller would. Build: cc -std=c99 -O2 -I. wair_mpc_replay.c <the objects of
 * wair_mpc.cpp, wair_daqp.cpp and the C files of third_party/daqp/src> -lstdc++ -lm.
 *
 * Usage: wair_mpc_replay FILE [PASSES]. FILE (text, whitespace-separated, numbers as printed by
 * %.17g or Python's repr, inf and nan allowed):
 *
 *   config H MU LAMBDA_MIN LAMBDA_X_MAX LAMBDA_Y_MAX CHECK_TOL ABOUT DLAMBDA DX GRID RESCUE
 *          COLD_GUESS MAX_ITER WARM_MAX_ITER CERTIFICATE_TOL QP_SOLVER DAQP_PRIMAL_TOL
 *                                                                (wair_mpc_config, in order)
 *   settings K       then K lines: NAME VALUE                      (ProxSuite's, in order)
 *   models M         then M lines: KEY XI LAMBDA_Y HESS[nu*nu] MAP[nu*(nu+4)]  (row-major)
 *   steps S          then S lines: X0[2] X_REF[2H] X_COP
 *
 * Output, one line per step of the first pass: STATUS FALLBACK ITERATIONS RELINEARISED U0[2]
 * PLAN[2H] (names as wair.control's, "-" for no fallback); then one line per pass: "time_ns"
 * and the S step times (ns). Each pass starts from wair_mpc_reset. Exit status 2 on bad usage
 * or input, 3 if a step asks for a model the file does not give or for a rescue (RESCUE must be 0).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "wair_mpc.h"

static FILE *input;

static void fail(const char *what) {
    fprintf(stderr, "wair_mpc_replay: %s\n", what);
    exit(2);
}

static void expect(const char *word) {
    char token[64];
    if (fscanf(input, "%63s", token) != 1 || strcmp(token, word) != 0) fail("unexpected input");
}

static double number(void) {
    char token[64], *end;
    if (fscanf(input, "%63s", token) != 1) fail("unexpected end of input");
    double value = strtod(token, &end);
    if (*end) fail("not a number");
    return value;
}

static void numbers(double *out, long n) {
    for (long i = 0; i < n; i++) out[i] = number();
}

static double *doubles(long n) {
    double *p = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (!p) fail("out of memory");
    return p;
}

static long long now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static wair_mpc *read_controller(int *horizon) {
    wair_mpc_config c;
    expect("config");
    c.horizon = (int)number();
    c.mu = number();
    c.lambda_min = number();
    c.lambda_x_max = number();
    c.lambda_y_max = number();
    c.check_tol = number();
    c.linearise_about = (int)number();
    c.relinearise_dlambda = number();
    c.relinearise_dx = number();
    c.lambda_grid = number();
    c.rescue = (int)number();
    c.policy.cold_guess = (int)number();
    c.policy.max_iter = (long)number();
    c.policy.warm_max_iter = (long)number();
    c.policy.certificate_tol = number();
    c.qp_solver = (int)number();
    c.daqp_primal_tol = number();
    wair_mpc *mpc = wair_mpc_create(&c);
    if (!mpc) fail("invalid config");
    expect("settings");
    long k = (long)number();
    for (long i = 0; i < k; i++) {
        char name[64];
        if (fscanf(input, "%63s", name) != 1) fail("unexpected end of input");
        if (wair_mpc_set_setting(mpc, name, number()) != 0) fail("invalid setting");
    }
    long nu = 2L * c.horizon;
    double *hess = doubles(nu * nu), *map = doubles(nu * (nu + 4));
    expect("models");
    long m = (long)number();
    for (long i = 0; i < m; i++) {
        long key = (long)number();
        double xi = number(), ly = number();
        numbers(hess, nu * nu);
        numbers(map, nu * (nu + 4));
        if (wair_mpc_set_model(mpc, key, xi, ly, hess, map) != 0) fail("invalid model");
    }
    free(hess);
    free(map);
    *horizon = c.horizon;
    return mpc;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) fail("usage: wair_mpc_replay FILE [PASSES]");
    int passes = argc == 3 ? atoi(argv[2]) : 1;
    if (passes < 1) fail("PASSES: expected a positive integer");
    input = fopen(argv[1], "r");
    if (!input) fail("cannot open FILE");
    int horizon;
    wair_mpc *mpc = read_controller(&horizon);
    expect("steps");
    long steps = (long)number(), width = 2 + 2L * horizon + 1;
    double *data = doubles(steps * width), *plan = doubles(2L * horizon);
    numbers(data, steps * width);
    fclose(input);
    long long *times = malloc(sizeof(long long) * (size_t)(steps > 0 ? steps : 1));
    if (!times) fail("out of memory");
    for (int pass = 0; pass < passes; pass++) {
        wair_mpc_reset(mpc, NULL);
        for (long s = 0; s < steps; s++) {
            const double *row = &data[s * width];
            wair_mpc_result r;
            long long t0 = now_ns();
            int status = wair_mpc_step(mpc, row, row + 2, row[width - 1], plan, &r);
            times[s] = now_ns() - t0;
            if (status == WAIR_NEED_MODEL || status == WAIR_NEED_RESCUE) {
                fprintf(stderr, "wair_mpc_replay: step %ld asked for %s\n", s, wair_status_name(status));
                return 3;
            }
            if (pass > 0) continue;
            const char *fallback = wair_fallback_name(r.fallback);
            printf("%s %s %d %d %.17g %.17g", wair_status_name(r.status), *fallback ? fallback : "-",
                   r.iterations, r.relinearised, r.u0[0], r.u0[1]);
            for (int i = 0; i < 2 * horizon; i++) printf(" %.17g", plan[i]);
            printf("\n");
        }
        printf("time_ns");
        for (long s = 0; s < steps; s++) printf(" %lld", times[s]);
        printf("\n");
    }
    wair_mpc_free(mpc);
    free(data);
    free(plan);
    free(times);
    return 0;
}
