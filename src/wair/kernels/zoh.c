/* The exact zero-order hold of a linear model, for wair.kernels._ext.zoh_series.
 *
 * For a square A (n x n, row-major) and a step dt > 0: F = e^{A dt} and Phi = int_0^dt e^{A s} ds,
 * so that x' = A x + B u + c with u, c held over the step gives x(dt) = F x(0) + Phi (B u + c).
 * Scaling: h = dt / 2^s with ||A h||_inf <= 1/2; P = sum_k (A h)^k / (k+1)! by Horner (15 terms,
 * the first omitted below 8e-19 relative), e^{A h} = I + A h P, Phi(h) = h P; then s doublings
 * Phi(2h) = (I + e^{A h}) Phi(h), e^{2 A h} = (e^{A h})^2. The same algorithm as the NumPy reference
 * in tests (and as wair.dynamics.vlip.zoh on 2 x 2), in plain loops: NumPy's per-call cost is ~3 us a
 * 12 x 12 product on small arrays, the HROM MPC's discretisation takes ~30 of them.
 */
#include <math.h>
#include <string.h>

#include "zoh.h"

#define TERMS 15
#define SQUARINGS_MAX 2000

/* out = a b (n x n). Where GCC can dispatch at load time, an AVX2 clone (measured 2x). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
__attribute__((target_clones("avx2", "default")))
#endif
static void product(int n, const double *a, const double *b, double *out) {
    for (int i = 0; i < n; i++) {
        double *row = out + (size_t)i * n;
        for (int j = 0; j < n; j++) row[j] = 0.0;
        for (int k = 0; k < n; k++) {
            const double aik = a[(size_t)i * n + k];
            const double *bk = b + (size_t)k * n;
            for (int j = 0; j < n; j++) row[j] += aik * bk[j];
        }
    }
}

int wair_zoh_series(int n, const double *a, double dt, double *f, double *phi, double *work) {
    const size_t nn = (size_t)n * n;
    double *m = work, *p = work + nn, *t = work + 2 * nn;
    double norm = 0.0;
    for (int i = 0; i < n; i++) {
        double row = 0.0;
        for (int j = 0; j < n; j++) row += fabs(a[(size_t)i * n + j]);
        norm = row > norm ? row : norm;
    }
    norm *= dt;
    if (!isfinite(norm)) return -1;
    int squarings = 0;
    double h = dt;
    while (norm > 0.5) {
        norm *= 0.5;
        h *= 0.5;
        if (++squarings > SQUARINGS_MAX) return -1;
    }
    for (size_t i = 0; i < nn; i++) m[i] = a[i] * h;
    memset(p, 0, nn * sizeof(double));
    for (int i = 0; i < n; i++) p[(size_t)i * n + i] = 1.0;
    for (int k = TERMS + 1; k > 1; k--) { /* P = I + M P / k */
        product(n, m, p, t);
        for (size_t i = 0; i < nn; i++) p[i] = t[i] / k;
        for (int i = 0; i < n; i++) p[(size_t)i * n + i] += 1.0;
    }
    product(n, m, p, f); /* e^{A h} = I + M P */
    for (int i = 0; i < n; i++) f[(size_t)i * n + i] += 1.0;
    for (size_t i = 0; i < nn; i++) phi[i] = h * p[i];
    for (int s = 0; s < squarings; s++) {
        product(n, f, phi, t); /* Phi += F Phi */
        for (size_t i = 0; i < nn; i++) phi[i] += t[i];
        product(n, f, f, t); /* F = F F */
        memcpy(f, t, nn * sizeof(double));
    }
    return 0;
}
